// The two passes of RefinePose's Levenberg-Marquardt iteration, exposed for the tests that check
// the hand-folded normal equations against the plain Jacobian product.
#pragma once

#include <cstddef>
#include <span>
#include <vector>

#include <Eigen/Core>

#include "geometry/camera_pose.h"
#include "geometry/pose_refinement.h"

namespace cpfloc::refinement_internal {

// A correspondence in front of the camera: its camera-frame point, pixel residual
// (projection - observation) and squared residual.
struct UsedResidual {
  double x, y, z;
  double r0, r1;
  double squared;
};

// Transforms the selected correspondences (`indices`, empty: all) by `pose`, keeps those in front
// of the camera in `residuals` (in order) and returns the sum of their robust losses.
double TransformAndCost(std::span<const Eigen::Vector2d> points2d,
                        std::span<const Eigen::Vector3d> points3d, std::span<const size_t> indices,
                        const CameraPose& pose, double focal, RobustLoss loss, double loss_scale,
                        std::vector<UsedResidual>* residuals);

struct WeightSums {
  double weighted_squares = 0.0;  // sum of IRLS weight * squared residual
  double weights = 0.0;           // sum of IRLS weights
};

// J^T W J and J^T W r over `residuals` for the update (rotation about `pivot` in the camera
// frame, translation, log f); with refine_focal false the 7th row and column are left 0.
WeightSums AccumulateNormalEquations(std::span<const UsedResidual> residuals,
                                     const Eigen::Vector3d& pivot, double focal, RobustLoss loss,
                                     double loss_scale, bool refine_focal,
                                     Eigen::Matrix<double, 7, 7>* hessian,
                                     Eigen::Matrix<double, 7, 1>* gradient);

}  // namespace cpfloc::refinement_internal
