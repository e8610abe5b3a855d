// COLMAP camera models: intrinsics, distortion, pixel <-> normalized image coordinates.
//
// Pixel convention (COLMAP's): (0, 0) is the top-left corner of the top-left pixel, so the centre
// of pixel (i, j) is (i + 0.5, j + 0.5); the principal point is given in the same convention.
// Normalized coordinates are undistorted points on the plane z = 1 of the camera frame.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "util/status.h"

namespace cpfloc {

// COLMAP's numeric model ids (src/colmap/sensor/models.h in COLMAP).
enum class CameraModelId : int {
  kSimplePinhole = 0,  // f, cx, cy
  kPinhole = 1,        // fx, fy, cx, cy
  kSimpleRadial = 2,   // f, cx, cy, k
  kRadial = 3,         // f, cx, cy, k1, k2
  kOpenCv = 4,         // fx, fy, cx, cy, k1, k2, p1, p2
  kFullOpenCv = 6,     // fx, fy, cx, cy, k1, k2, p1, p2, k3, k4, k5, k6
};

// Distortion coefficients accepted (normalized image coordinates). Real lenses in these models
// stay well inside (|k1| < 1 for wide-angle lenses); the bounds only refuse values that make the
// camera meaningless (issue 13: SIMPLE_RADIAL k = 1e10 put the camera 90 km away).
inline constexpr double kMaxRadialCoefficient = 10.0;      // k, k1..k6
inline constexpr double kMaxTangentialCoefficient = 1.0;   // p1, p2

class CameraModel {
 public:
  // Validates the parameter count and values (finite, focal > 0, principal point inside
  // [0, width] x [0, height], width/height > 0, |radial| <= kMaxRadialCoefficient,
  // |tangential| <= kMaxTangentialCoefficient); messages name the field and the limit.
  static StatusOr<CameraModel> Create(int colmap_model_id, int width, int height,
                                      const std::vector<double>& params);
  static StatusOr<CameraModel> Create(const std::string& model_name, int width, int height,
                                      const std::vector<double>& params);

  // "SIMPLE_PINHOLE, PINHOLE, ..., FULL_OPENCV": every model Create accepts (for messages).
  static std::string SupportedModelNames();
  // "SIMPLE_PINHOLE", ... or "" for an unknown id; the parameter count, or -1.
  static std::string ModelName(int colmap_model_id);
  static int ModelIdFromName(const std::string& model_name);
  static int NumParams(int colmap_model_id);

  CameraModelId model_id() const { return model_id_; }
  std::string model_name() const { return ModelName(static_cast<int>(model_id_)); }
  int width() const { return width_; }
  int height() const { return height_; }
  const std::vector<double>& params() const { return params_; }
  double focal_x() const;
  double focal_y() const;
  double mean_focal() const { return 0.5 * (focal_x() + focal_y()); }
  Eigen::Vector2d principal_point() const;
  bool has_distortion() const;

  // Pixel -> undistorted normalized coordinates. Undistortion is a Newton iteration; nullopt when
  // it does not converge to a point where the distortion is locally invertible (a pixel beyond
  // the fold of a strongly non-monotonic distortion): the caller drops that keypoint.
  std::optional<Eigen::Vector2d> ImageToNormalized(const Eigen::Vector2d& pixel) const;
  // Undistorted normalized coordinates -> pixel (applies the distortion).
  Eigen::Vector2d NormalizedToImage(const Eigen::Vector2d& normalized) const;

  // Distortion in normalized coordinates: undistorted -> distorted.
  Eigen::Vector2d Distort(const Eigen::Vector2d& undistorted) const;
  // The same and its analytic 2x2 Jacobian d distorted / d undistorted (the undistortion's
  // Newton step; identity for the pinhole models).
  Eigen::Vector2d DistortWithJacobian(const Eigen::Vector2d& undistorted, Eigen::Matrix2d* jacobian) const;

 private:
  CameraModel() = default;

  CameraModelId model_id_ = CameraModelId::kSimplePinhole;
  int width_ = 0;
  int height_ = 0;
  std::vector<double> params_;
};

}  // namespace cpfloc
