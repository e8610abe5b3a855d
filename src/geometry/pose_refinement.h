// Non-linear refinement of a pose (and optionally the focal length) on 2D-3D correspondences:
// Levenberg-Marquardt on pixel reprojection error with a robust loss (iteratively reweighted).
#pragma once

#include <cstddef>
#include <span>

#include <Eigen/Core>

#include "geometry/camera_pose.h"
#include "util/status.h"

namespace cpfloc {

enum class RobustLoss { kTrivial, kHuber, kCauchy };

struct PoseRefinementOptions {
  int max_iterations = 30;
  RobustLoss loss = RobustLoss::kCauchy;
  double loss_scale = 2.0;     // pixels: residuals beyond it are down-weighted
  bool refine_focal = false;   // also refine the focal length (log-parametrised, stays > 0)
  double relative_cost_tolerance = 1e-6;  // stop when an accepted step improves less

  Status Validate() const;
};

struct PoseRefinementSummary {
  int iterations = 0;
  double initial_cost = 0.0;  // robust cost sum over the used correspondences
  double final_cost = 0.0;
  size_t num_used = 0;        // correspondences in front of the camera at the start
};

// points2d are centred pixels (principal point subtracted, undistorted); projection is
// focal * (x / z, y / z) of cam_from_world * X. `indices` selects correspondences (empty: all).
// Points behind the camera are ignored. Never produces NaN: a non-finite step is rejected.
PoseRefinementSummary RefinePose(std::span<const Eigen::Vector2d> points2d,
                                 std::span<const Eigen::Vector3d> points3d,
                                 std::span<const size_t> indices,
                                 const PoseRefinementOptions& options, CameraPose* cam_from_world,
                                 double* focal);

}  // namespace cpfloc
