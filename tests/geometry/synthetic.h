// Random exact / noisy absolute-pose problems for the geometry tests.
#pragma once

#include <random>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "geometry/camera_pose.h"

namespace cpfloc::testing {

inline Eigen::Matrix3d RandomRotation(std::mt19937_64& rng) {
  std::normal_distribution<double> normal(0.0, 1.0);
  Eigen::Quaterniond q(normal(rng), normal(rng), normal(rng), normal(rng));
  return q.normalized().toRotationMatrix();
}

// A camera looking at points spread in front of it: depths in [depth_min, depth_max], image
// coordinates within +-half_fov_tan of the optical axis.
inline CameraPose RandomPose(std::mt19937_64& rng) {
  std::uniform_real_distribution<double> uniform(-2.0, 2.0);
  CameraPose pose;
  pose.rotation = RandomRotation(rng);
  pose.translation = Eigen::Vector3d(uniform(rng), uniform(rng), uniform(rng));
  return pose;
}

// A world point that lands in front of `pose`, in the view cone, at depth in [2, 10].
inline Eigen::Vector3d RandomVisiblePoint(const CameraPose& pose, double half_fov_tan,
                                          std::mt19937_64& rng) {
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  std::uniform_real_distribution<double> depth(2.0, 10.0);
  const double z = depth(rng);
  const Eigen::Vector3d cam(unit(rng) * half_fov_tan * z, unit(rng) * half_fov_tan * z, z);
  return pose.rotation.transpose() * (cam - pose.translation);
}

inline Eigen::Vector2d Project(const CameraPose& pose, double focal, const Eigen::Vector3d& X) {
  const Eigen::Vector3d cam = pose.Transform(X);
  return focal * cam.head<2>() / cam.z();
}

inline double RotationErrorRelative(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  return (a - b).norm() / b.norm();
}

inline double PoseError(const CameraPose& estimate, const CameraPose& truth) {
  const double rotation_error = (estimate.rotation - truth.rotation).norm();
  const double center_error =
      (estimate.center() - truth.center()).norm() / std::max(1.0, truth.center().norm());
  return std::max(rotation_error, center_error);
}

}  // namespace cpfloc::testing
