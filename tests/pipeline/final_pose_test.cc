// METHOD.md step 11 and the refinement after it: the RANSAC pose, and a refined focal that
// leaves the focal range is rejected in favour of the RANSAC pose.
#include "pipeline/final_pose.h"

#include <gtest/gtest.h>

#include <random>

#include "geometry/synthetic.h"

namespace cpfloc {
namespace {

using testing::Project;
using testing::RandomPose;
using testing::RandomVisiblePoint;

struct Scene {
  CameraPose truth;
  std::vector<Eigen::Vector2d> points2d;
  std::vector<Eigen::Vector3d> points3d;
};

// 200 points seen by a camera of focal 1000 px with 0.5 px noise.
Scene MakeScene() {
  std::mt19937_64 rng(31);
  std::normal_distribution<double> noise(0.0, 0.5);
  Scene scene;
  scene.truth = RandomPose(rng);
  for (int i = 0; i < 200; ++i) {
    scene.points3d.push_back(RandomVisiblePoint(scene.truth, 0.5, rng));
    scene.points2d.push_back(Project(scene.truth, 1000.0, scene.points3d.back()) +
                             Eigen::Vector2d(noise(rng), noise(rng)));
  }
  return scene;
}

TEST(FinalPoseTest, RefinedFocalInsideTheRangeIsKept) {
  const Scene scene = MakeScene();
  PoseStageOptions options;  // focal range [0.3, 10] x 1000 px
  // RANSAC with a focal 1 % off, as the PFL focal can be; the refinement recovers it.
  auto pose = EstimateFinalPose(scene.points2d, scene.points3d, {}, 990.0, options);
  ASSERT_TRUE(pose.ok() && pose->success);
  EXPECT_EQ(pose->focal, 990.0);
  const auto refinement = RefineFinalPose(scene.points2d, scene.points3d, true, 1000.0, options, &*pose);
  ASSERT_TRUE(refinement.ok()) << refinement.status().ToString();
  EXPECT_TRUE(refinement->kept);
  EXPECT_TRUE(refinement->rejection.empty());
  EXPECT_NEAR(pose->focal, 1000.0, 5.0);
  EXPECT_GT(pose->inliers.size(), 190u);
}

TEST(FinalPoseTest, RefinedFocalOutsideTheRangeKeepsTheRansacPose) {
  const Scene scene = MakeScene();
  PoseStageOptions options;
  options.max_focal_factor = 0.995;  // at most 995 px: the true 1000 px is outside
  auto pose = EstimateFinalPose(scene.points2d, scene.points3d, {}, 990.0, options);
  ASSERT_TRUE(pose.ok() && pose->success);
  const FinalPose ransac = *pose;
  const auto refinement = RefineFinalPose(scene.points2d, scene.points3d, true, 1000.0, options, &*pose);
  ASSERT_TRUE(refinement.ok()) << refinement.status().ToString();
  EXPECT_FALSE(refinement->kept);
  EXPECT_NE(refinement->rejection.find("outside the focal range"), std::string::npos)
      << refinement->rejection;
  EXPECT_EQ(pose->focal, 990.0);
  EXPECT_EQ(pose->cam_from_local.rotation, ransac.cam_from_local.rotation);
  EXPECT_EQ(pose->cam_from_local.translation, ransac.cam_from_local.translation);
  EXPECT_EQ(pose->inliers, ransac.inliers);
  // Without focal refinement the range does not apply: the pose is refined at 990 px.
  const auto fixed_focal = RefineFinalPose(scene.points2d, scene.points3d, false, 1000.0, options, &*pose);
  ASSERT_TRUE(fixed_focal.ok()) << fixed_focal.status().ToString();
  EXPECT_TRUE(fixed_focal->kept);
  EXPECT_EQ(pose->focal, 990.0);
}

// The focal range in pixels (min_focal_px / max_focal_px, issue 17) bounds the refined focal as
// the factors do (issue 11), and an empty range is an error, not a silent pass.
TEST(FinalPoseTest, RefinedFocalOutsideThePixelRangeKeepsTheRansacPose) {
  const Scene scene = MakeScene();
  PoseStageOptions options;
  options.min_focal_px = 900.0;
  options.max_focal_px = 995.0;  // the true 1000 px is outside
  auto pose = EstimateFinalPose(scene.points2d, scene.points3d, {}, 990.0, options);
  ASSERT_TRUE(pose.ok() && pose->success);
  const auto refinement = RefineFinalPose(scene.points2d, scene.points3d, true, 1000.0, options, &*pose);
  ASSERT_TRUE(refinement.ok()) << refinement.status().ToString();
  EXPECT_FALSE(refinement->kept);
  EXPECT_NE(refinement->rejection.find("995"), std::string::npos) << refinement->rejection;
  EXPECT_EQ(pose->focal, 990.0);
  options.max_focal_px = 800.0;  // below min_focal_px
  EXPECT_FALSE(RefineFinalPose(scene.points2d, scene.points3d, true, 1000.0, options, &*pose).ok());
}

TEST(FinalPoseTest, KeypointIdsOfTheWrongSizeAreAnError) {
  const Scene scene = MakeScene();
  const std::vector<uint32_t> ids(3, 0);
  const auto pose = EstimateFinalPose(scene.points2d, scene.points3d, ids, 1000.0, PoseStageOptions());
  ASSERT_FALSE(pose.ok());
  EXPECT_NE(pose.status().message().find("sample_groups"), std::string::npos);
}

}  // namespace
}  // namespace cpfloc
