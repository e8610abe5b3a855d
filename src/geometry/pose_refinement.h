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
  // Stop when the Gauss-Newton step still to go is shorter than this many standard deviations
  // of the estimate (Mahalanobis length under the covariance below). It replaced a relative
  // cost tolerance, which can stop early along the focal-depth valley of a narrow view (the cost
  // falls by a tiny fraction while the pose still moves); measured: same iterations, same
  // minimum on every set (docs/BENCHMARKS.md, issue 17).
  double step_tolerance_sigmas = 1e-2;
  // With refine_focal: a Gaussian prior on log f, ((log f - log focal_prior) /
  // focal_prior_relative_sigma)^2 in units of the residuals' pixel variance (estimated from the
  // starting residuals). 0: no prior.
  double focal_prior = 0.0;
  double focal_prior_relative_sigma = 0.0;

  Status Validate() const;
};

// The estimate's uncertainty: covariance = sigma^2 (J^T W J + prior)^-1 at the solution, with
// sigma^2 the weighted residual variance. Parameters: rotation (rad, about the points'
// centroid, camera frame), translation (m, camera frame), log f (when refined).
struct PoseUncertainty {
  bool valid = false;            // the normal equations were positive definite
  double pixel_sigma = 0.0;      // estimated residual standard deviation per axis (px)
  double focal_stddev = 0.0;     // px; 0 without refine_focal
  double axial_stddev = 0.0;     // camera centre along the optical axis (m)
  double focal_axial_correlation = 0.0;  // of log f and the axial centre (0 without focal)
};

struct PoseRefinementSummary {
  int iterations = 0;
  double initial_cost = 0.0;  // robust cost sum over the used correspondences (+ prior)
  double final_cost = 0.0;
  size_t num_used = 0;        // correspondences in front of the camera at the start
  bool converged = false;     // stopped by step_tolerance_sigmas (not by max_iterations)
  PoseUncertainty uncertainty;
};

// points2d are centred pixels (principal point subtracted, undistorted); projection is
// focal * (x / z, y / z) of cam_from_world * X. `indices` selects correspondences (empty: all).
// Points behind the camera are ignored. Never produces NaN: a non-finite step is rejected.
// The rotation is updated about the centroid of the points in the camera frame, so that rotation
// and translation stay decoupled for a distant (telephoto) camera.
PoseRefinementSummary RefinePose(std::span<const Eigen::Vector2d> points2d,
                                 std::span<const Eigen::Vector3d> points3d,
                                 std::span<const size_t> indices,
                                 const PoseRefinementOptions& options, CameraPose* cam_from_world,
                                 double* focal);

}  // namespace cpfloc
