#include "eval/pose_error.h"

#include <algorithm>
#include <cmath>

namespace cpfloc {

PoseError ComputePoseError(const Eigen::Quaterniond& estimated_rotation,
                           const Eigen::Vector3d& estimated_translation,
                           const Eigen::Quaterniond& reference_rotation,
                           const Eigen::Vector3d& reference_translation) {
  const Eigen::Quaterniond qe = estimated_rotation.normalized();
  const Eigen::Quaterniond qr = reference_rotation.normalized();
  const Eigen::Vector3d ce = -(qe.conjugate() * estimated_translation);
  const Eigen::Vector3d cr = -(qr.conjugate() * reference_translation);
  PoseError error;
  error.position_m = (ce - cr).norm();
  // |<qe, qr>| = cos(angle / 2) for either sign of either quaternion.
  const double dot = std::min(1.0, std::abs(qe.coeffs().dot(qr.coeffs())));
  error.rotation_deg = 2.0 * std::acos(dot) * 180.0 / M_PI;
  return error;
}

}  // namespace cpfloc
