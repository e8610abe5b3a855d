// Errors between an estimated and a reference cam_from_world pose: camera-centre distance and
// the angle of the relative rotation (sign of the quaternions irrelevant).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace cpfloc {

struct PoseError {
  double position_m = 0.0;    // |C_est - C_ref|, C = -R^T t
  double rotation_deg = 0.0;  // angle of R_est R_ref^T
};

PoseError ComputePoseError(const Eigen::Quaterniond& estimated_rotation,
                           const Eigen::Vector3d& estimated_translation,
                           const Eigen::Quaterniond& reference_rotation,
                           const Eigen::Vector3d& reference_translation);

}  // namespace cpfloc
