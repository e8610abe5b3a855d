// Perspective-three-point: camera pose from three bearing / world point pairs.
//
// Method: the degenerate-conic ("lambda twist") formulation of M. Persson and K. Nordberg,
// "Lambda Twist: An Accurate Fast Robust Perspective Three Point (P3P) Solver", ECCV 2018.
// The depths lambda_i satisfy |lambda_i y_i - lambda_j y_j|^2 = |X_i - X_j|^2; two homogeneous
// quadratic forms built from these equations span a pencil whose degenerate member (a root of a
// cubic) factors into two lines through the origin; on each line one quadratic gives the depth
// ratio, one distance the scale. Depths are polished by Gauss-Newton and the pose follows from
// the two triangles. Our own implementation.
//
// Preconditions: bearings are unit vectors in the camera frame (x_cam direction), pairwise
// distinct; the three world points are not collinear. Degenerate or non-finite input yields 0
// solutions (never NaN). Up to 4 poses, cam_from_world, with all three points in front.
#pragma once

#include <vector>

#include <Eigen/Core>

#include "geometry/camera_pose.h"

namespace cpfloc {

// Appends nothing on failure; clears `poses` first. Returns the number of solutions.
int SolveP3P(const Eigen::Vector3d bearings[3], const Eigen::Vector3d points[3],
             std::vector<CameraPose>* poses);

}  // namespace cpfloc
