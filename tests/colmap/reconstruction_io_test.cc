#include "colmap/reconstruction_io.h"

#include <gtest/gtest.h>

#include <filesystem>

#include "colmap/test_models.h"
#include "test_support/datasets.h"
#include "util/progress.h"

namespace cpfloc::colmap {
namespace {

namespace fs = std::filesystem;
using testing::ExpectIdentical;
using testing::MakeSmallReconstruction;
using testing::ReadText;
using testing::WriteText;

class ReconstructionIoTest : public ::testing::Test {
 protected:
  void SetUp() override {
    Progress::SetQuiet(true);
    dir_ = cpfloc::testing::MakeTempDir("colmap-io");
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string Sub(const std::string& name) const { return (fs::path(dir_) / name).string(); }
  std::string dir_;
};

size_t NumObservations(const Reconstruction& r) {
  size_t total = 0;
  for (const auto& [id, point] : r.points3D) total += point.track.size();
  return total;
}

TEST_F(ReconstructionIoTest, ReadsTheCastleMapWithTheCountsOfItsReadme) {
  CPFLOC_REQUIRE_DATASET(dataset, "strecha_castle_p30");
  auto read = ReadReconstruction(dataset + "/map");
  ASSERT_TRUE(read.ok()) << read.status().ToString();
  const Reconstruction& r = *read;
  ASSERT_EQ(r.cameras.size(), 1u);
  const Camera& camera = r.cameras.begin()->second;
  EXPECT_EQ(camera.model, CameraModelId::kSimpleRadial);
  EXPECT_EQ(camera.width, 1600u);
  EXPECT_EQ(camera.height, 1067u);
  ASSERT_EQ(camera.params.size(), 4u);
  EXPECT_NEAR(camera.params[0], 1434.853, 1e-3);  // README: f=1434.853
  EXPECT_NEAR(camera.params[3], -0.00238, 1e-5);  // README: k=-0.00238
  EXPECT_EQ(r.images.size(), 24u);
  EXPECT_EQ(r.points3D.size(), 14454u);
  const size_t observations = NumObservations(r);
  EXPECT_EQ(observations, 56382u);
  EXPECT_NEAR(static_cast<double>(observations) / r.points3D.size(), 3.90, 0.005);
  size_t keypoints = 0;
  size_t triangulated = 0;
  for (const auto& [id, image] : r.images) {
    keypoints += image.points2D.size();
    for (const Point2D& p : image.points2D) triangulated += p.point3D_id >= 0 ? 1 : 0;
    EXPECT_NEAR(image.cam_from_world_rotation.norm(), 1.0, 1e-9) << image.name;
    EXPECT_EQ(image.camera_id, camera.camera_id);
  }
  EXPECT_EQ(keypoints, 144540u);  // README: 144,540 keypoints in all
  EXPECT_EQ(triangulated, observations);
}

TEST_F(ReconstructionIoTest, EveryCastleTrackElementPointsBackToItsPoint) {
  CPFLOC_REQUIRE_DATASET(dataset, "strecha_castle_p30");
  auto read = ReadReconstructionText(dataset + "/map");
  ASSERT_TRUE(read.ok()) << read.status().ToString();
  size_t checked = 0;
  for (const auto& [point3D_id, point] : read->points3D) {
    ASSERT_FALSE(point.track.empty());
    for (const TrackElement& element : point.track) {
      const Image& image = read->images.at(element.image_id);
      ASSERT_LT(element.point2D_idx, image.points2D.size());
      EXPECT_EQ(image.points2D[element.point2D_idx].point3D_id, static_cast<int64_t>(point3D_id));
      ++checked;
    }
  }
  EXPECT_EQ(checked, 56382u);
}

TEST_F(ReconstructionIoTest, CastleTextToBinaryAndBackIsBitwiseIdentical) {
  CPFLOC_REQUIRE_DATASET(dataset, "strecha_castle_p30");
  auto text = ReadReconstructionText(dataset + "/map");
  ASSERT_TRUE(text.ok()) << text.status().ToString();
  ASSERT_TRUE(WriteReconstructionBinary(*text, Sub("bin")).ok());
  auto binary = ReadReconstruction(Sub("bin"), ModelFormat::kBinary);
  ASSERT_TRUE(binary.ok()) << binary.status().ToString();
  ExpectIdentical(*text, *binary);
  // Binary layout sizes, computed from COLMAP's record layout.
  EXPECT_EQ(fs::file_size(Sub("bin/cameras.bin")), 8u + 4 + 4 + 8 + 8 + 4 * 8);
  uint64_t image_bytes = 8;
  for (const auto& [id, image] : text->images)
    image_bytes += 4 + 7 * 8 + 4 + image.name.size() + 1 + 8 + 24 * image.points2D.size();
  EXPECT_EQ(fs::file_size(Sub("bin/images.bin")), image_bytes);
  EXPECT_EQ(fs::file_size(Sub("bin/points3D.bin")), 8u + 14454 * (8 + 24 + 3 + 8 + 8) + 56382 * 8);
}

TEST_F(ReconstructionIoTest, CastleTextRoundTripIsBitwiseIdentical) {
  CPFLOC_REQUIRE_DATASET(dataset, "strecha_castle_p30");
  auto original = ReadReconstructionText(dataset + "/map");
  ASSERT_TRUE(original.ok()) << original.status().ToString();
  ASSERT_TRUE(WriteReconstructionText(*original, Sub("txt")).ok());
  auto again = ReadReconstruction(Sub("txt"));  // auto: no .bin files, so text
  ASSERT_TRUE(again.ok()) << again.status().ToString();
  ExpectIdentical(*original, *again);
}

TEST_F(ReconstructionIoTest, SmallModelRoundTripsInBothFormats) {
  const Reconstruction r = MakeSmallReconstruction();
  ASSERT_TRUE(WriteReconstructionText(r, Sub("t")).ok());
  ASSERT_TRUE(WriteReconstructionBinary(r, Sub("b")).ok());
  auto text = ReadReconstruction(Sub("t"), ModelFormat::kText);
  ASSERT_TRUE(text.ok()) << text.status().ToString();
  ExpectIdentical(r, *text);
  auto binary = ReadReconstruction(Sub("b"), ModelFormat::kBinary);
  ASSERT_TRUE(binary.ok()) << binary.status().ToString();
  ExpectIdentical(r, *binary);
  // The image without points2D has an empty second line in images.txt.
  EXPECT_NE(ReadText(Sub("t/images.txt")).find("0003.jpg\n\n"), std::string::npos);
}

TEST_F(ReconstructionIoTest, AutoPrefersBinaryAndIgnoresNewerColmapFiles) {
  Reconstruction r = MakeSmallReconstruction();
  ASSERT_TRUE(WriteReconstructionBinary(r, Sub("m")).ok());
  Reconstruction text_version = r;
  text_version.points3D.at(100).error = 99.0;  // marks which format was read
  ASSERT_TRUE(WriteReconstructionText(text_version, Sub("m")).ok());
  WriteText(Sub("m/rigs.txt"), "# Rig calib list\n1 1\n1 REF_SENSOR\n");
  WriteText(Sub("m/frames.bin"), std::string("\x01\x02garbage", 9));
  WriteText(Sub("m/project.ini"), "[General]\n");
  auto read = ReadReconstruction(Sub("m"));
  ASSERT_TRUE(read.ok()) << read.status().ToString();
  EXPECT_EQ(read->points3D.at(100).error, 0.37);
  fs::remove(Sub("m/points3D.bin"));
  read = ReadReconstruction(Sub("m"));
  ASSERT_TRUE(read.ok()) << read.status().ToString();
  EXPECT_EQ(read->points3D.at(100).error, 99.0);
}

TEST_F(ReconstructionIoTest, TextReaderToleratesCommentsBlankLinesCrlfAndEmptyPointLines) {
  fs::create_directories(Sub("m"));
  WriteText(Sub("m/cameras.txt"), "# comment\r\n\r\n  1 PINHOLE 640 480 500 500 320 240  \r\n");
  WriteText(Sub("m/images.txt"),
            "# Image list\n\n"
            "3 1 0 0 0 0.5 -1 2 1 my image.png\n"
            "\n"
            "\n# between images\n"
            "4 0.7071067811865476 0.7071067811865476 0 0 1 2 3 1 b.png\r\n"
            "1.5 2.5 -1 3.5 4.5 8\r\n");
  WriteText(Sub("m/points3D.txt"), "\n# points\n8 1 2 3 +10 20 30 0.5 4 1\n");
  auto read = ReadReconstruction(Sub("m"));
  ASSERT_TRUE(read.ok()) << read.status().ToString();
  ASSERT_EQ(read->images.size(), 2u);
  EXPECT_EQ(read->images.at(3).name, "my image.png");
  EXPECT_TRUE(read->images.at(3).points2D.empty());
  ASSERT_EQ(read->images.at(4).points2D.size(), 2u);
  EXPECT_EQ(read->images.at(4).points2D[1].xy, Eigen::Vector2d(3.5, 4.5));
  EXPECT_EQ(read->images.at(4).points2D[1].point3D_id, 8);
  EXPECT_EQ(read->points3D.at(8).rgb, (std::array<uint8_t, 3>{10, 20, 30}));
  EXPECT_EQ(read->cameras.at(1).params, (std::vector<double>{500, 500, 320, 240}));
}

TEST_F(ReconstructionIoTest, EmptyFilesGiveAnEmptyReconstruction) {
  fs::create_directories(Sub("m"));
  for (const char* name : {"cameras.txt", "images.txt", "points3D.txt"})
    WriteText(Sub(std::string("m/") + name), "");
  auto read = ReadReconstruction(Sub("m"));
  ASSERT_TRUE(read.ok()) << read.status().ToString();
  EXPECT_TRUE(read->cameras.empty());
  EXPECT_TRUE(read->images.empty());
  EXPECT_TRUE(read->points3D.empty());
  ASSERT_TRUE(WriteReconstructionBinary(*read, Sub("b")).ok());
  auto binary = ReadReconstruction(Sub("b"));
  ASSERT_TRUE(binary.ok()) << binary.status().ToString();
  EXPECT_TRUE(binary->points3D.empty());
}

}  // namespace
}  // namespace cpfloc::colmap
