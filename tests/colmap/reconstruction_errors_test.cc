// Bad input to the model readers: each case must fail with a Status naming the file and the
// line (text) or record (binary), never crash.
#include <gtest/gtest.h>

#include <filesystem>

#include "colmap/reconstruction_io.h"
#include "colmap/test_models.h"
#include "test_support/datasets.h"
#include "util/progress.h"

namespace cpfloc::colmap {
namespace {

namespace fs = std::filesystem;
using testing::MakeSmallReconstruction;
using testing::ReadText;
using testing::WriteText;

class ReconstructionErrorsTest : public ::testing::Test {
 protected:
  void SetUp() override {
    Progress::SetQuiet(true);
    dir_ = cpfloc::testing::MakeTempDir("colmap-errors");
    ASSERT_TRUE(WriteReconstructionText(MakeSmallReconstruction(), dir_).ok());
    ASSERT_TRUE(WriteReconstructionBinary(MakeSmallReconstruction(), dir_).ok());
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string File(const std::string& name) const { return (fs::path(dir_) / name).string(); }

  // Replaces the first occurrence of `from` in a model file.
  void Edit(const std::string& name, const std::string& from, const std::string& to) {
    std::string text = ReadText(File(name));
    const size_t at = text.find(from);
    ASSERT_NE(at, std::string::npos) << from;
    text.replace(at, from.size(), to);
    WriteText(File(name), text);
  }
  // Expects the text reader to fail with a message holding "<file>:<line>:" and `fragment`.
  void ExpectTextError(const std::string& name, int line, const std::string& fragment) {
    auto read = ReadReconstruction(dir_, ModelFormat::kText);
    ASSERT_FALSE(read.ok());
    const std::string& message = read.status().message();
    EXPECT_NE(message.find(File(name) + ":" + std::to_string(line) + ":"), std::string::npos)
        << message;
    EXPECT_NE(message.find(fragment), std::string::npos) << message;
  }
  void ExpectBinaryError(const std::string& name, const std::string& fragment) {
    auto read = ReadReconstruction(dir_, ModelFormat::kBinary);
    ASSERT_FALSE(read.ok());
    const std::string& message = read.status().message();
    EXPECT_NE(message.find(File(name)), std::string::npos) << message;
    EXPECT_NE(message.find(fragment), std::string::npos) << message;
  }
  std::string dir_;
};

// Line numbers below follow the writer's layout: 3 header lines in cameras.txt, so camera 1 is
// line 4; 4 header lines in images.txt, image 2 on lines 5-6, image 5 on 7-8, image 9 on 9-10;
// 3 header lines in points3D.txt, point 100 on line 4, 101 on 5, 102 on 6, 103 on 7.

TEST_F(ReconstructionErrorsTest, BadNumberInCameras) {
  Edit("cameras.txt", "1 SIMPLE_RADIAL 1600", "1 SIMPLE_RADIAL 16x0");
  ExpectTextError("cameras.txt", 4, "WIDTH '16x0' is not an integer");
}

TEST_F(ReconstructionErrorsTest, UnknownCameraModel) {
  Edit("cameras.txt", "SIMPLE_RADIAL", "SIMPLE_RADIALX");
  ExpectTextError("cameras.txt", 4, "unknown camera model 'SIMPLE_RADIALX'");
}

TEST_F(ReconstructionErrorsTest, WrongParameterCount) {
  Edit("cameras.txt", " -0.00237746008542927", "");
  ExpectTextError("cameras.txt", 4, "has 4 params, the line has 3");
}

TEST_F(ReconstructionErrorsTest, NonFiniteParameter) {
  Edit("cameras.txt", "-0.00237746008542927", "nan");
  ExpectTextError("cameras.txt", 4, "'nan' is not a finite number");
}

TEST_F(ReconstructionErrorsTest, UnknownCameraIdInImages) {
  Edit("images.txt", " 7 seq/0002.jpg", " 8 seq/0002.jpg");
  ExpectTextError("images.txt", 7, "unknown camera id 8");
}

TEST_F(ReconstructionErrorsTest, MissingImageFields) {
  Edit("images.txt", " 7 seq/0002.jpg", "");
  ExpectTextError("images.txt", 7, "missing CAMERA_ID");
}

TEST_F(ReconstructionErrorsTest, Points2DNotInTriples) {
  Edit("images.txt", "14 24 103", "14 24");
  ExpectTextError("images.txt", 8, "11 values, not a multiple of 3");
}

TEST_F(ReconstructionErrorsTest, TruncatedImagesFileWithoutPointsLine) {
  std::string text = ReadText(File("images.txt"));
  text.resize(text.find("0003.jpg") + 8);  // drops the last image's POINTS2D line
  WriteText(File("images.txt"), text);
  ExpectTextError("images.txt", 9, "ends before its POINTS2D line");
}

TEST_F(ReconstructionErrorsTest, TrackNamesUnknownImage) {
  Edit("points3D.txt", " 2 0 5 1\n", " 2 0 6 1\n");
  ExpectTextError("points3D.txt", 4, "unknown image id 6");
}

TEST_F(ReconstructionErrorsTest, TrackPoint2DIndexOutOfRange) {
  Edit("points3D.txt", " 2 0 5 1\n", " 2 0 5 4\n");
  ExpectTextError("points3D.txt", 4, "point2D index 4 out of range");
}

TEST_F(ReconstructionErrorsTest, TrackAndPoint2DDisagree) {
  Edit("points3D.txt", " 2 0 5 1\n", " 2 0 5 2\n");
  ExpectTextError("points3D.txt", 4, "names point3D 102, not 100");
}

TEST_F(ReconstructionErrorsTest, EmptyTrack) {
  Edit("points3D.txt", "2.5 5 3\n", "2.5\n");
  ExpectTextError("points3D.txt", 7, "point3D 103 has an empty track");
}

TEST_F(ReconstructionErrorsTest, OddTrackValues) {
  Edit("points3D.txt", "2.5 5 3\n", "2.5 5\n");
  ExpectTextError("points3D.txt", 7, "not pairs");
}

TEST_F(ReconstructionErrorsTest, ColourOutOfRange) {
  Edit("points3D.txt", " 255 0 17 ", " 256 0 17 ");
  ExpectTextError("points3D.txt", 4, "R '256' is not an integer in [0, 255]");
}

TEST_F(ReconstructionErrorsTest, DuplicatePointId) {
  Edit("points3D.txt", "\n103 ", "\n102 ");
  ExpectTextError("points3D.txt", 7, "");  // either the track check or the duplicate check
}

TEST_F(ReconstructionErrorsTest, Point2DNamesPointMissingFromPoints3D) {
  std::string text = ReadText(File("points3D.txt"));
  text.erase(text.find("\n103 ") + 1);  // drops point 103; image 5 still names it
  WriteText(File("points3D.txt"), text);
  ExpectTextError("images.txt", 8, "point2D 3 names point3D 103, which does not exist");
}

TEST_F(ReconstructionErrorsTest, MissingFilesAreNotFound) {
  fs::remove(File("points3D.txt"));
  auto read = ReadReconstruction(dir_, ModelFormat::kText);
  ASSERT_FALSE(read.ok());
  EXPECT_EQ(read.status().code(), StatusCode::kNotFound);
  EXPECT_NE(read.status().message().find(File("points3D.txt")), std::string::npos);
  auto missing_dir = ReadReconstruction(dir_ + "/nope");
  ASSERT_FALSE(missing_dir.ok());
  EXPECT_EQ(missing_dir.status().code(), StatusCode::kNotFound);
  EXPECT_NE(missing_dir.status().message().find(dir_ + "/nope"), std::string::npos);
  fs::remove(File("points3D.bin"));
  auto neither = ReadReconstruction(dir_);
  ASSERT_FALSE(neither.ok());
  EXPECT_EQ(neither.status().code(), StatusCode::kNotFound);
  EXPECT_NE(neither.status().message().find("points3D.bin"), std::string::npos);
}

TEST_F(ReconstructionErrorsTest, TruncationsOfEveryBinaryFileAreErrors) {
  for (const char* name : {"cameras.bin", "images.bin", "points3D.bin"}) {
    const std::string original = ReadText(File(name));
    ASSERT_GT(original.size(), 8u);
    // Every length would take seconds (each try reads the whole model); odd strides still cut
    // every field type at every byte position.
    for (size_t length = 0; length < original.size(); length += (length < 16 ? 1 : 3)) {
      WriteText(File(name), original.substr(0, length));
      auto read = ReadReconstruction(dir_, ModelFormat::kBinary);
      ASSERT_FALSE(read.ok()) << name << " cut to " << length;
      EXPECT_NE(read.status().message().find(File(name)), std::string::npos)
          << read.status().message();
    }
    WriteText(File(name), original);
  }
  // A cut inside a record names the record.
  const std::string points = ReadText(File("points3D.bin"));
  WriteText(File("points3D.bin"), points.substr(0, points.size() - 3));
  ExpectBinaryError("points3D.bin", "record 3 (0-based) of 4 (point3D_id 103)");
  ExpectBinaryError("points3D.bin", "truncated");
}

TEST_F(ReconstructionErrorsTest, TrailingBytesInBinaryAreAnError) {
  WriteText(File("cameras.bin"), ReadText(File("cameras.bin")) + "xyz");
  ExpectBinaryError("cameras.bin", "3 unexpected bytes after the last record");
}

TEST_F(ReconstructionErrorsTest, BinaryUnknownModelIdAndCameraId) {
  std::string cameras = ReadText(File("cameras.bin"));
  const std::string pristine = cameras;
  cameras[8 + 4] = 42;  // model id of the first camera
  WriteText(File("cameras.bin"), cameras);
  ExpectBinaryError("cameras.bin", "record 0 (0-based) of 2 (camera_id 1)");
  ExpectBinaryError("cameras.bin", "unknown camera model id 42");
  cameras = pristine;
  cameras[8] = 3;  // camera_id 1 -> 3: images now name an unknown camera id 1
  WriteText(File("cameras.bin"), cameras);
  ExpectBinaryError("images.bin", "record 0 (0-based) of 3 (image_id 2)");
  ExpectBinaryError("images.bin", "unknown camera id 1");
}

TEST_F(ReconstructionErrorsTest, BinaryHugeCountIsATruncationNotAnAllocation) {
  std::string points = ReadText(File("points3D.bin"));
  for (int k = 0; k < 8; ++k) points[k] = static_cast<char>(0xff);
  WriteText(File("points3D.bin"), points);
  ExpectBinaryError("points3D.bin", "point3D count 18446744073709551615");
}

TEST_F(ReconstructionErrorsTest, WritersRejectModelsTheyCannotWriteFaithfully) {
  Reconstruction r = MakeSmallReconstruction();
  r.cameras.at(7).params.pop_back();
  const Status binary = WriteReconstructionBinary(r, dir_ + "/w");
  EXPECT_EQ(binary.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(binary.message().find("camera 7"), std::string::npos) << binary.message();
  r = MakeSmallReconstruction();
  r.images.at(2).name = "two\nlines";
  EXPECT_FALSE(WriteReconstructionText(r, dir_ + "/w").ok());
}

}  // namespace
}  // namespace cpfloc::colmap
