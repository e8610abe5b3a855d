#include "eval/pose_error.h"

#include <gtest/gtest.h>

#include <cmath>

namespace cpfloc {
namespace {

TEST(PoseErrorTest, HandComputedErrors) {
  // Reference: identity rotation, camera centre at the origin (t = 0).
  const Eigen::Quaterniond identity = Eigen::Quaterniond::Identity();
  // Estimate: rotated 10 degrees about z, centre at (3, 4, 0): t = -R C.
  const Eigen::Quaterniond rotation(Eigen::AngleAxisd(10.0 * M_PI / 180.0, Eigen::Vector3d::UnitZ()));
  const Eigen::Vector3d centre(3.0, 4.0, 0.0);
  const Eigen::Vector3d translation = -(rotation * centre);
  const PoseError e = ComputePoseError(rotation, translation, identity, Eigen::Vector3d::Zero());
  EXPECT_NEAR(e.position_m, 5.0, 1e-12);  // |(3, 4, 0)|
  EXPECT_NEAR(e.rotation_deg, 10.0, 1e-9);
}

TEST(PoseErrorTest, QuaternionSignDoesNotMatter) {
  const Eigen::Quaterniond q(Eigen::AngleAxisd(0.3, Eigen::Vector3d(1, 2, 3).normalized()));
  Eigen::Quaterniond negated = q;
  negated.coeffs() *= -1.0;
  const Eigen::Vector3d t(1, -2, 5);
  const PoseError e = ComputePoseError(negated, t, q, t);
  EXPECT_NEAR(e.position_m, 0.0, 1e-12);
  EXPECT_NEAR(e.rotation_deg, 0.0, 1e-5);
}

// world->camera translation vs camera centre: two poses with the same t but different rotations
// have different centres.
TEST(PoseErrorTest, UsesCentresNotTranslations) {
  const Eigen::Quaterniond q1 = Eigen::Quaterniond::Identity();
  const Eigen::Quaterniond q2(Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitY()));
  const Eigen::Vector3d t(0, 0, 2);  // C1 = (0, 0, -2); C2 = -R2^T t = (0, 0, 2)
  const PoseError e = ComputePoseError(q2, t, q1, t);
  EXPECT_NEAR(e.position_m, 4.0, 1e-12);
  EXPECT_NEAR(e.rotation_deg, 180.0, 1e-6);
}

}  // namespace
}  // namespace cpfloc
