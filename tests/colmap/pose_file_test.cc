#include "colmap/pose_file.h"

#include <gtest/gtest.h>

#include <filesystem>

#include "colmap/test_models.h"
#include "test_support/datasets.h"

namespace cpfloc::colmap {
namespace {

namespace fs = std::filesystem;
using testing::SameBits;
using testing::WriteText;

class PoseFileTest : public ::testing::Test {
 protected:
  void SetUp() override { dir_ = cpfloc::testing::MakeTempDir("colmap-poses"); }
  void TearDown() override { fs::remove_all(dir_); }
  std::string File(const std::string& name) const { return (fs::path(dir_) / name).string(); }
  void ExpectError(const std::string& text, int line, const std::string& fragment) {
    WriteText(File("p.txt"), text);
    auto read = ReadPoseFile(File("p.txt"));
    ASSERT_FALSE(read.ok()) << text;
    EXPECT_EQ(read.status().code(), StatusCode::kInvalidArgument);
    EXPECT_NE(read.status().message().find(File("p.txt") + ":" + std::to_string(line) + ":"),
              std::string::npos)
        << read.status().message();
    EXPECT_NE(read.status().message().find(fragment), std::string::npos) << read.status().message();
  }
  std::string dir_;
};

TEST_F(PoseFileTest, ReadsTheCastleReferencePoses) {
  CPFLOC_REQUIRE_DATASET(dataset, "strecha_castle_p30");
  auto poses = ReadPoseFile(dataset + "/queries/reference_poses.txt");
  ASSERT_TRUE(poses.ok()) << poses.status().ToString();
  ASSERT_EQ(poses->size(), 6u);
  const NamedPose& first = poses->front();
  EXPECT_EQ(first.name, "0002.jpg");
  EXPECT_EQ(first.cam_from_world_rotation.w(), 0.5276330026032111);
  EXPECT_EQ(first.cam_from_world_rotation.x(), -0.6471554938425217);
  EXPECT_EQ(first.cam_from_world_translation.z(), 10.998699390663983);
  for (const NamedPose& pose : *poses)
    EXPECT_NEAR(pose.cam_from_world_rotation.norm(), 1.0, 1e-12) << pose.name;
  // The independent ground truth of the same queries reads too and agrees to centimetres.
  auto gt = ReadPoseFile(dataset + "/queries/strecha_gt_poses.txt");
  ASSERT_TRUE(gt.ok()) << gt.status().ToString();
  ASSERT_EQ(gt->size(), 6u);
  for (size_t i = 0; i < 6; ++i) {
    const auto center = [](const NamedPose& p) {
      return Eigen::Vector3d(
          -(p.cam_from_world_rotation.conjugate() * p.cam_from_world_translation));
    };
    EXPECT_EQ((*gt)[i].name, (*poses)[i].name);
    EXPECT_LT((center((*gt)[i]) - center((*poses)[i])).norm(), 0.1);  // README: max 8.2 cm
  }
}

TEST_F(PoseFileTest, RoundTripIsBitwiseExact) {
  std::vector<NamedPose> poses(2);
  poses[0].name = "x/a.jpg";
  poses[0].cam_from_world_rotation =
      Eigen::Quaterniond(Eigen::AngleAxisd(0.3, Eigen::Vector3d(1, 2, 3).normalized()));
  poses[0].cam_from_world_translation = Eigen::Vector3d(1.0 / 3.0, -2e-17, 12345.678901234567);
  poses[1].name = "b.jpg";
  ASSERT_TRUE(WritePoseFile(poses, File("out.txt")).ok());
  auto read = ReadPoseFile(File("out.txt"));
  ASSERT_TRUE(read.ok()) << read.status().ToString();
  ASSERT_EQ(read->size(), 2u);
  for (size_t i = 0; i < 2; ++i) {
    EXPECT_EQ((*read)[i].name, poses[i].name);
    for (int k = 0; k < 4; ++k) {
      EXPECT_TRUE(SameBits((*read)[i].cam_from_world_rotation.coeffs()[k],
                           poses[i].cam_from_world_rotation.coeffs()[k]));
    }
    for (int k = 0; k < 3; ++k) {
      EXPECT_TRUE(SameBits((*read)[i].cam_from_world_translation[k],
                           poses[i].cam_from_world_translation[k]));
    }
  }
}

TEST_F(PoseFileTest, BadLinesNameFileAndLine) {
  ExpectError("a.jpg 1 0 0 0 1 2 3\n\n# c\nb.jpg 1 0 0 0 1 2 3\na.jpg 1 0 0 0 4 5 6\n", 5,
              "duplicate name 'a.jpg' (first on line 1)");
  ExpectError("a.jpg 1 0 0 0 1 2\n", 1, "missing TZ");
  ExpectError("a.jpg 1 0 0 0 1 2 3 4\n", 1, "1 values after TZ");
  ExpectError("a.jpg 1 0 0 0 1 two 3\n", 1, "TY 'two' is not a finite number");
  ExpectError("a.jpg 2 0 0 0 1 2 3\n", 1, "has norm 2.0");
  ExpectError("a.jpg 1 0 0 0 inf 2 3\n", 1, "TX 'inf' is not a finite number");
}

TEST_F(PoseFileTest, MissingFileIsNotFound) {
  auto read = ReadPoseFile(File("none.txt"));
  ASSERT_FALSE(read.ok());
  EXPECT_EQ(read.status().code(), StatusCode::kNotFound);
  EXPECT_NE(read.status().message().find(File("none.txt")), std::string::npos);
}

}  // namespace
}  // namespace cpfloc::colmap
