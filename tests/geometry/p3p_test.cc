#include "geometry/solvers/p3p.h"

#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "geometry/synthetic.h"

namespace cpfloc {
namespace {

using testing::RandomPose;
using testing::RandomVisiblePoint;

TEST(P3PTest, RecoversTruePoseOnRandomExactProblems) {
  std::mt19937_64 rng(42);
  constexpr int kTrials = 2000;
  int found = 0;
  double worst = 0.0;
  std::vector<CameraPose> poses;
  for (int trial = 0; trial < kTrials; ++trial) {
    const CameraPose truth = RandomPose(rng);
    Eigen::Vector3d points[3], bearings[3];
    for (int i = 0; i < 3; ++i) {
      points[i] = RandomVisiblePoint(truth, 0.6, rng);
      bearings[i] = truth.Transform(points[i]).normalized();
    }
    const int n = SolveP3P(bearings, points, &poses);
    ASSERT_EQ(n, static_cast<int>(poses.size()));
    ASSERT_LE(n, 4);
    double best = 1e100;
    for (const CameraPose& pose : poses) {
      ASSERT_TRUE(pose.rotation.allFinite() && pose.translation.allFinite());
      EXPECT_NEAR(pose.rotation.determinant(), 1.0, 1e-9);
      const double rotation_error = (pose.rotation - truth.rotation).norm();
      const double translation_error =
          (pose.translation - truth.translation).norm() / std::max(1.0, truth.translation.norm());
      best = std::min(best, std::max(rotation_error, translation_error));
    }
    if (best <= 1e-6) ++found;
    else worst = std::max(worst, best);
  }
  // Success rate on well-conditioned random problems.
  EXPECT_GE(found, kTrials - 2) << "worst miss " << worst;
  RecordProperty("p3p_success_rate", std::to_string(static_cast<double>(found) / kTrials));
  std::printf("P3P: true pose found (rel err <= 1e-6) in %d / %d problems\n", found, kTrials);
}

TEST(P3PTest, EverySolutionReprojectsTheThreePoints) {
  std::mt19937_64 rng(7);
  std::vector<CameraPose> poses;
  for (int trial = 0; trial < 200; ++trial) {
    const CameraPose truth = RandomPose(rng);
    Eigen::Vector3d points[3], bearings[3];
    for (int i = 0; i < 3; ++i) {
      points[i] = RandomVisiblePoint(truth, 0.6, rng);
      bearings[i] = truth.Transform(points[i]).normalized();
    }
    SolveP3P(bearings, points, &poses);
    for (const CameraPose& pose : poses) {
      for (int i = 0; i < 3; ++i) {
        const Eigen::Vector3d cam = pose.Transform(points[i]);
        EXPECT_GT(cam.z(), 0.0);
        EXPECT_LT((cam.normalized() - bearings[i]).norm(), 1e-7);
      }
    }
  }
}

TEST(P3PTest, DegenerateInputGivesNoSolutions) {
  std::vector<CameraPose> poses;
  const Eigen::Vector3d collinear[3] = {{0, 0, 5}, {1, 1, 6}, {2, 2, 7}};
  const Eigen::Vector3d bearings[3] = {Eigen::Vector3d(0, 0, 1),
                                       Eigen::Vector3d(1, 1, 6).normalized(),
                                       Eigen::Vector3d(2, 2, 7).normalized()};
  EXPECT_EQ(SolveP3P(bearings, collinear, &poses), 0);
  EXPECT_TRUE(poses.empty());

  const Eigen::Vector3d points[3] = {{0, 0, 5}, {1, 0, 6}, {0, 1, 7}};
  const Eigen::Vector3d same[3] = {Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(0, 0, 1),
                                   Eigen::Vector3d(0, 1, 7).normalized()};
  EXPECT_EQ(SolveP3P(same, points, &poses), 0);

  const Eigen::Vector3d coincident[3] = {{0, 0, 5}, {0, 0, 5}, {0, 1, 7}};
  EXPECT_EQ(SolveP3P(bearings, coincident, &poses), 0);

  const double nan = std::nan("");
  const Eigen::Vector3d with_nan[3] = {{nan, 0, 5}, {1, 0, 6}, {0, 1, 7}};
  EXPECT_EQ(SolveP3P(bearings, with_nan, &poses), 0);
  const Eigen::Vector3d zero_bearing[3] = {Eigen::Vector3d::Zero(), bearings[1], bearings[2]};
  EXPECT_EQ(SolveP3P(zero_bearing, points, &poses), 0);
}

}  // namespace
}  // namespace cpfloc
