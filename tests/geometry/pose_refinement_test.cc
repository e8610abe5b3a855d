#include "geometry/pose_refinement.h"

#include <random>

#include <gtest/gtest.h>

#include "geometry/synthetic.h"

namespace cpfloc {
namespace {

using testing::Project;
using testing::RandomPose;
using testing::RandomVisiblePoint;

TEST(PoseRefinementTest, ReducesErrorOnNoisyDataWithOutliers) {
  for (const bool refine_focal : {false, true}) {
    std::mt19937_64 rng(refine_focal ? 31 : 32);
    std::normal_distribution<double> noise(0.0, 1.0);
    std::uniform_real_distribution<double> image(-500.0, 500.0);
    const CameraPose truth = RandomPose(rng);
    const double focal = 1200.0;
    std::vector<Eigen::Vector2d> points2d;
    std::vector<Eigen::Vector3d> points3d;
    for (int i = 0; i < 200; ++i) {
      points3d.push_back(RandomVisiblePoint(truth, 0.5, rng));
      points2d.push_back(i % 10 == 0 ? Eigen::Vector2d(image(rng), image(rng))
                                     : Project(truth, focal, points3d.back()) +
                                           Eigen::Vector2d(noise(rng), noise(rng)));
    }
    CameraPose start = truth;
    start.rotation = Eigen::AngleAxisd(0.02, Eigen::Vector3d(1, 2, 3).normalized()) * truth.rotation;
    start.translation += Eigen::Vector3d(0.05, -0.04, 0.03);
    double estimated_focal = refine_focal ? focal * 1.05 : focal;
    const double start_error = testing::PoseError(start, truth);
    PoseRefinementOptions options;
    options.refine_focal = refine_focal;
    ASSERT_TRUE(options.Validate().ok());
    const PoseRefinementSummary summary =
        RefinePose(points2d, points3d, {}, options, &start, &estimated_focal);
    EXPECT_LT(summary.final_cost, summary.initial_cost);
    EXPECT_EQ(summary.num_used, 200u);
    const double final_error = testing::PoseError(start, truth);
    EXPECT_LT(final_error, start_error / 10.0) << "refine_focal " << refine_focal;
    EXPECT_LT(final_error, 5e-3);
    EXPECT_NEAR(start.rotation.determinant(), 1.0, 1e-12);
    if (refine_focal) EXPECT_NEAR(estimated_focal, focal, 0.01 * focal);
    else EXPECT_EQ(estimated_focal, focal);
  }
}

TEST(PoseRefinementTest, ExactDataStaysExactAndSubsetsAreRespected) {
  std::mt19937_64 rng(33);
  const CameraPose truth = RandomPose(rng);
  std::vector<Eigen::Vector2d> points2d;
  std::vector<Eigen::Vector3d> points3d;
  for (int i = 0; i < 20; ++i) {
    points3d.push_back(RandomVisiblePoint(truth, 0.5, rng));
    points2d.push_back(Project(truth, 800.0, points3d.back()));
  }
  points2d[0] += Eigen::Vector2d(300.0, 0.0);  // excluded below
  std::vector<size_t> subset;
  for (size_t i = 1; i < 20; ++i) subset.push_back(i);
  CameraPose pose = truth;
  double focal = 800.0;
  PoseRefinementOptions options;
  options.loss = RobustLoss::kTrivial;
  const PoseRefinementSummary summary = RefinePose(points2d, points3d, subset, options, &pose, &focal);
  EXPECT_EQ(summary.num_used, 19u);
  EXPECT_LT(testing::PoseError(pose, truth), 1e-9);
  PoseRefinementOptions bad;
  bad.loss_scale = 0.0;
  EXPECT_FALSE(bad.Validate().ok());
}

}  // namespace
}  // namespace cpfloc
