// A camera's pose as cam_from_world: x_cam = rotation * X_world + translation (COLMAP's convention).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace cpfloc {

struct CameraPose {
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();

  // Camera centre in world coordinates: -R^T t.
  Eigen::Vector3d center() const { return -rotation.transpose() * translation; }
  // Unit quaternion of `rotation` (w, x, y, z via Eigen's accessors).
  Eigen::Quaterniond quaternion() const { return Eigen::Quaterniond(rotation).normalized(); }
  // World point into the camera frame.
  Eigen::Vector3d Transform(const Eigen::Vector3d& point_world) const {
    return rotation * point_world + translation;
  }
};

}  // namespace cpfloc
