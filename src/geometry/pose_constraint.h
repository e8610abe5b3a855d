// A pose prior as a hard constraint on RANSAC hypotheses (issue 15): a hypothesis whose camera
// centre lies outside a ball, or whose rotation is too far from a given one (a full rotation, or
// only the direction of gravity), scores as having no inliers, so RANSAC never keeps it.
#pragma once

#include <cmath>
#include <optional>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "geometry/camera_pose.h"

namespace cpfloc {

struct PoseConstraint {
  // The camera centre must lie within `radius` of `centre` (the estimator's frame).
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  double radius = 0.0;
  // Optional: cam_from_world rotation within `max_angle_rad` of this one (geodesic angle).
  std::optional<Eigen::Quaterniond> cam_from_world_rotation;
  // Optional: the world's `gravity_world` direction, rotated into the camera, within
  // `max_angle_rad` of `gravity_camera` (both unit vectors). Ignored when a full rotation is set.
  std::optional<Eigen::Vector3d> gravity_world;
  Eigen::Vector3d gravity_camera = Eigen::Vector3d::UnitY();
  double max_angle_rad = 0.0;

  bool Admits(const CameraPose& cam_from_world) const {
    if ((cam_from_world.center() - centre).squaredNorm() > radius * radius) return false;
    if (cam_from_world_rotation) {
      const Eigen::Quaterniond q(cam_from_world.rotation);
      return q.normalized().angularDistance(*cam_from_world_rotation) <= max_angle_rad;
    }
    if (gravity_world) {
      const Eigen::Vector3d seen = cam_from_world.rotation * *gravity_world;
      const double cosine = seen.normalized().dot(gravity_camera);
      return cosine >= std::cos(max_angle_rad);
    }
    return true;
  }
};

}  // namespace cpfloc
