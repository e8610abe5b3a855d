// Absolute pose by RANSAC over 2D-3D correspondences: known focal (P3P) and unknown focal (P4Pf).
//
// points2d are centred pixels: principal point subtracted and undistorted (in pixels, i.e.
// CameraModel::ImageToNormalized(p) * focal, or p - principal point for a pinhole camera).
// Scores are pixel reprojection errors against `pixel_threshold`; points behind the camera count
// as outliers. `sample_groups` (optional, one id per correspondence, e.g. the query keypoint):
// a minimal sample never holds two correspondences of one group. `constraint` (optional, a pose
// prior): a hypothesis it does not admit scores as no inliers (infinite MSAC score).
#pragma once

#include <cstddef>
#include <span>
#include <vector>

#include <Eigen/Core>

#include "geometry/camera_pose.h"
#include "geometry/pose_constraint.h"
#include "geometry/pose_refinement.h"
#include "geometry/ransac/ransac.h"
#include "geometry/solvers/p4pf.h"
#include "util/status.h"

namespace cpfloc {

struct PoseWithFocal {
  CameraPose cam_from_world;
  double focal = 0.0;
};

struct PoseHypothesis {
  CameraPose cam_from_world;
  double focal = 0.0;
  size_t num_inliers = 0;
  double score = 0.0;  // MSAC score, lower is better
};

struct AbsolutePoseResult {
  bool success = false;  // false: fewer correspondences than a sample, or no inlier at all
  CameraPose cam_from_world;
  double focal = 0.0;  // the given focal, or the estimated one
  size_t num_inliers = 0;
  std::vector<size_t> inlier_indices;
  std::vector<char> inlier_mask;
  RansacStats stats;
  // Best distinct hypotheses (RansacOptions::num_hypotheses_to_keep), most inliers first.
  std::vector<PoseHypothesis> hypotheses;
};

// What every estimator below holds: the correspondences, their sample groups, the pose
// constraint and the squared pixel threshold, with the data half of the RANSAC contract.
class CorrespondenceEstimatorBase {
 public:
  size_t num_data() const { return points2d_.size(); }
  uint32_t SampleGroup(size_t i) const {
    return sample_groups_.empty() ? static_cast<uint32_t>(i) : sample_groups_[i];
  }

 protected:
  CorrespondenceEstimatorBase(std::span<const Eigen::Vector2d> points2d,
                              std::span<const Eigen::Vector3d> points3d, double pixel_threshold,
                              std::span<const uint32_t> sample_groups,
                              const PoseConstraint* constraint);

  std::span<const Eigen::Vector2d> points2d_;
  std::span<const Eigen::Vector3d> points3d_;
  std::span<const uint32_t> sample_groups_;
  const PoseConstraint* constraint_;
  double squared_threshold_;
  mutable std::vector<size_t> scratch_inliers_;  // Refine's inlier indices
};

// Scoring of a pose with its own focal, shared by the unknown-focal estimators.
class PoseWithFocalEstimatorBase : public CorrespondenceEstimatorBase {
 public:
  using Model = PoseWithFocal;
  double ScoreModel(const Model& model, size_t* num_inliers) const;
  void InlierMask(const Model& model, std::vector<char>* mask) const;

 protected:
  using CorrespondenceEstimatorBase::CorrespondenceEstimatorBase;
};

// Known focal: P3P on bearings normalize(x / f, y / f, 1). Model = CameraPose.
class KnownFocalPoseEstimator : public CorrespondenceEstimatorBase {
 public:
  using Model = CameraPose;
  static constexpr int kSampleSize = 3;

  KnownFocalPoseEstimator(std::span<const Eigen::Vector2d> points2d,
                          std::span<const Eigen::Vector3d> points3d, double focal,
                          double pixel_threshold, std::span<const uint32_t> sample_groups = {},
                          const PoseConstraint* constraint = nullptr);

  int GenerateModels(const size_t* sample, std::vector<Model>* models) const;
  double ScoreModel(const Model& model, size_t* num_inliers) const;
  void InlierMask(const Model& model, std::vector<char>* mask) const;
  void Refine(Model* model) const;

 private:
  std::vector<Eigen::Vector3d> bearings_;
  double focal_;
};

// Unknown focal: P4Pf. Model = PoseWithFocal.
class UnknownFocalPoseEstimator : public PoseWithFocalEstimatorBase {
 public:
  static constexpr int kSampleSize = 4;

  UnknownFocalPoseEstimator(std::span<const Eigen::Vector2d> points2d,
                            std::span<const Eigen::Vector3d> points3d,
                            const P4PfOptions& p4pf_options, double pixel_threshold,
                            std::span<const uint32_t> sample_groups = {},
                            const PoseConstraint* constraint = nullptr);

  int GenerateModels(const size_t* sample, std::vector<Model>* models) const;
  void Refine(Model* model) const;

 private:
  P4PfOptions p4pf_options_;
  mutable std::vector<CameraPose> scratch_poses_;
  mutable std::vector<double> scratch_focals_;
};

// Unknown focal by P3P over a focal grid: each 3-point sample is solved at every focal of
// `focals` (ascending), each solution scored at its focal. Where few matches are correct, a
// correct triple is far likelier than a correct quadruple (P4Pf), and its pose at the grid's
// nearest focal already gathers the inliers that LO then refines with f. Model = PoseWithFocal.
class FocalGridPoseEstimator : public PoseWithFocalEstimatorBase {
 public:
  static constexpr int kSampleSize = 3;

  FocalGridPoseEstimator(std::span<const Eigen::Vector2d> points2d,
                         std::span<const Eigen::Vector3d> points3d, std::span<const double> focals,
                         double pixel_threshold, std::span<const uint32_t> sample_groups = {},
                         const PoseConstraint* constraint = nullptr);

  int GenerateModels(const size_t* sample, std::vector<Model>* models) const;
  void Refine(Model* model) const;

 private:
  std::span<const double> focals_;
  mutable std::vector<CameraPose> scratch_poses_;
};

// The focals of a grid over [min_focal, max_focal] whose neighbours differ by the factor `step`
// (> 1), both ends included.
std::vector<double> GeometricFocalGrid(double min_focal, double max_focal, double step);

// Squared pixel reprojection error, or +infinity when the point is behind the camera.
double SquaredReprojectionError(const CameraPose& cam_from_world, double focal,
                                const Eigen::Vector2d& point2d, const Eigen::Vector3d& point3d);

// Errors: size mismatches (points3d, sample_groups when given), bad threshold or options.
StatusOr<AbsolutePoseResult> EstimateAbsolutePose(std::span<const Eigen::Vector2d> points2d,
                                                  std::span<const Eigen::Vector3d> points3d,
                                                  double focal, const RansacOptions& ransac_options,
                                                  double pixel_threshold,
                                                  std::span<const uint32_t> sample_groups = {},
                                                  const PoseConstraint* constraint = nullptr);

StatusOr<AbsolutePoseResult> EstimateAbsolutePoseUnknownFocal(
    std::span<const Eigen::Vector2d> points2d, std::span<const Eigen::Vector3d> points3d,
    const P4PfOptions& p4pf_options, const RansacOptions& ransac_options, double pixel_threshold,
    std::span<const uint32_t> sample_groups = {}, const PoseConstraint* constraint = nullptr);

// Errors as EstimateAbsolutePoseUnknownFocal, and an empty or non-positive focal grid.
StatusOr<AbsolutePoseResult> EstimateAbsolutePoseFocalGrid(
    std::span<const Eigen::Vector2d> points2d, std::span<const Eigen::Vector3d> points3d,
    std::span<const double> focals,
    const RansacOptions& ransac_options, double pixel_threshold,
    std::span<const uint32_t> sample_groups = {}, const PoseConstraint* constraint = nullptr);

}  // namespace cpfloc
