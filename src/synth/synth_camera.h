// The shared camera of a synthetic scene (SIMPLE_RADIAL or PINHOLE, one focal length) and its
// projection, with COLMAP's pixel convention ((0, 0) is the top-left corner of the top-left pixel).
#pragma once

#include <cstdint>

#include <Eigen/Core>

#include "colmap/reconstruction.h"
#include "synth/synth_options.h"

namespace cpfloc::synth {

struct SynthCamera {
  SynthCameraModel model = SynthCameraModel::kSimpleRadial;
  uint32_t width = 0;
  uint32_t height = 0;
  double focal = 0.0;
  double cx = 0.0;
  double cy = 0.0;
  double k = 0.0;  // SIMPLE_RADIAL only

  static SynthCamera FromOptions(const SynthOptions& options) {
    SynthCamera camera;
    camera.model = options.camera_model;
    camera.width = options.image_width;
    camera.height = options.image_height;
    camera.focal = options.focal_length_px;
    camera.cx = 0.5 * options.image_width;
    camera.cy = 0.5 * options.image_height;
    camera.k = options.camera_model == SynthCameraModel::kSimpleRadial ? options.radial_k : 0.0;
    return camera;
  }

  // The query camera: the map camera with options.query_focal_length_px when it is set.
  static SynthCamera QueryFromOptions(const SynthOptions& options) {
    SynthCamera camera = FromOptions(options);
    if (options.query_focal_length_px > 0.0) camera.focal = options.query_focal_length_px;
    return camera;
  }

  // COLMAP parameters: SIMPLE_RADIAL f cx cy k, PINHOLE fx fy cx cy.
  colmap::Camera ToColmap(uint32_t camera_id) const {
    colmap::Camera camera;
    camera.camera_id = camera_id;
    camera.width = width;
    camera.height = height;
    if (model == SynthCameraModel::kPinhole) {
      camera.model = colmap::CameraModelId::kPinhole;
      camera.params = {focal, focal, cx, cy};
    } else {
      camera.model = colmap::CameraModelId::kSimpleRadial;
      camera.params = {focal, cx, cy, k};
    }
    return camera;
  }

  // Projects a point given in the camera frame. False when it is behind the camera or where the
  // radial distortion stops being monotonic (the model folds there, so the pixel is meaningless).
  bool Project(const Eigen::Vector3d& point_in_camera, Eigen::Vector2d* pixel) const {
    if (point_in_camera.z() <= 0.0) return false;
    const double u = point_in_camera.x() / point_in_camera.z();
    const double v = point_in_camera.y() / point_in_camera.z();
    const double r2 = u * u + v * v;
    // d(r * (1 + k r^2)) / dr = 1 + 3 k r^2 must stay clearly positive.
    if (1.0 + 3.0 * k * r2 < 0.1) return false;
    const double radial = 1.0 + k * r2;
    *pixel = Eigen::Vector2d(focal * u * radial + cx, focal * v * radial + cy);
    return true;
  }

  bool IsInside(const Eigen::Vector2d& pixel, double margin) const {
    return pixel.x() >= margin && pixel.y() >= margin && pixel.x() <= width - margin &&
           pixel.y() <= height - margin;
  }
};

}  // namespace cpfloc::synth
