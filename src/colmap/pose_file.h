// Pose files of the visual-localization benchmark: `name qw qx qy qz tx ty tz`, world-to-camera
// (cam_from_world, x_cam = R(q) X + t). Blank lines and lines starting with '#' are skipped.
#pragma once

#include <map>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "util/status.h"

namespace cpfloc::colmap {

struct NamedPose {
  std::string name;
  Eigen::Quaterniond cam_from_world_rotation = Eigen::Quaterniond::Identity();
  Eigen::Vector3d cam_from_world_translation = Eigen::Vector3d::Zero();
};

// Errors name the file and line number; duplicate names are an error.
StatusOr<std::vector<NamedPose>> ReadPoseFile(const std::string& path);
Status WritePoseFile(const std::vector<NamedPose>& poses, const std::string& path);

}  // namespace cpfloc::colmap
