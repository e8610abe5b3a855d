// OpenCV SIFT -> RootSIFT on a real castle query image, and clear errors for bad files.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "features/sift_extractor.h"
#include "test_support/datasets.h"
#include "util/descriptor.h"

namespace cpfloc {
namespace {

using ::testing::HasSubstr;

struct TempDir {
  std::string path = testing::MakeTempDir("cpfloc-features-test");
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path, ec);
  }
};

void ExpectKeypointsInside(const ExtractedFeatures& f) {
  for (size_t i = 0; i < f.keypoints_xy.size() / 2; ++i) {
    const float x = f.keypoints_xy[2 * i], y = f.keypoints_xy[2 * i + 1];
    ASSERT_TRUE(x >= 0.0f && x <= static_cast<float>(f.image_width)) << "keypoint " << i << " x " << x;
    ASSERT_TRUE(y >= 0.0f && y <= static_cast<float>(f.image_height)) << "keypoint " << i << " y " << y;
  }
}

TEST(ExtractRootSiftTest, CastleQueryImageGivesThousandsOfRootSiftFeaturesInsideTheImage) {
  CPFLOC_REQUIRE_DATASET(castle, "strecha_castle_p30");
  const SiftExtractionOptions options;
  const auto features = ExtractRootSift(castle + "/queries/images/0002.jpg", options);
  ASSERT_TRUE(features.ok()) << features.status().ToString();
  EXPECT_EQ(features->image_width, 1600u);  // dataset README: downscaled to 1600x1067
  EXPECT_EQ(features->image_height, 1067u);
  const size_t n = features->keypoints_xy.size() / 2;
  ASSERT_EQ(features->keypoints_xy.size(), 2 * n);
  ASSERT_EQ(features->descriptors.size(), n * kDescriptorDim);
  std::printf("0002.jpg: %zu keypoints\n", n);
  EXPECT_GE(n, 2000u);
  EXPECT_LE(n, options.max_features);
  ExpectKeypointsInside(*features);
  // Spread over the image, not piled in a corner: keypoints in every quadrant.
  int quadrants[4] = {0, 0, 0, 0};
  for (size_t i = 0; i < n; ++i) {
    const bool right = features->keypoints_xy[2 * i] > 0.5f * features->image_width;
    const bool bottom = features->keypoints_xy[2 * i + 1] > 0.5f * features->image_height;
    ++quadrants[2 * bottom + right];
  }
  for (int q = 0; q < 4; ++q) EXPECT_GT(quadrants[q], 0) << "quadrant " << q;
  EXPECT_EQ(DetectDescriptorKind(features->descriptors, n), DescriptorKind::kRootSift);
  // Deterministic: the same file gives the same features.
  const auto again = ExtractRootSift(castle + "/queries/images/0002.jpg", options);
  ASSERT_TRUE(again.ok());
  EXPECT_EQ(again->keypoints_xy, features->keypoints_xy);
  EXPECT_EQ(again->descriptors, features->descriptors);
}

TEST(ExtractRootSiftTest, DownscaledExtractionReportsOriginalPixels) {
  CPFLOC_REQUIRE_DATASET(castle, "strecha_castle_p30");
  SiftExtractionOptions options;
  options.max_image_size = 800;
  options.max_features = 1000;
  const auto features = ExtractRootSift(castle + "/queries/images/0002.jpg", options);
  ASSERT_TRUE(features.ok()) << features.status().ToString();
  EXPECT_EQ(features->image_width, 1600u);
  EXPECT_EQ(features->image_height, 1067u);
  const size_t n = features->keypoints_xy.size() / 2;
  EXPECT_GE(n, 500u);
  ExpectKeypointsInside(*features);
  float max_x = 0;
  for (size_t i = 0; i < n; ++i) max_x = std::max(max_x, features->keypoints_xy[2 * i]);
  EXPECT_GT(max_x, 800.0f);  // scaled back to the 1600 px image
}

TEST(ExtractRootSiftTest, MissingFileIsNotFoundNamingIt) {
  TempDir dir;
  const std::string path = dir.path + "/absent.jpg";
  const auto features = ExtractRootSift(path);
  ASSERT_FALSE(features.ok());
  EXPECT_EQ(features.status().code(), StatusCode::kNotFound);
  EXPECT_THAT(features.status().message(), HasSubstr(path));
}

TEST(ExtractRootSiftTest, TextFileNamedJpgIsInvalidArgumentNamingIt) {
  TempDir dir;
  const std::string path = dir.path + "/not_an_image.jpg";
  std::ofstream(path) << "this is not a JPEG\n";
  const auto features = ExtractRootSift(path);
  ASSERT_FALSE(features.ok());
  EXPECT_EQ(features.status().code(), StatusCode::kInvalidArgument);
  EXPECT_THAT(features.status().message(), HasSubstr(path));
  EXPECT_THAT(features.status().message(), HasSubstr("decode"));
}

TEST(ExtractRootSiftTest, EmptyFileAndDirectoryAreClearErrors) {
  TempDir dir;
  const std::string empty = dir.path + "/empty.jpg";
  std::ofstream{empty};
  const auto from_empty = ExtractRootSift(empty);
  ASSERT_FALSE(from_empty.ok());
  EXPECT_EQ(from_empty.status().code(), StatusCode::kInvalidArgument);
  EXPECT_THAT(from_empty.status().message(), HasSubstr(empty));

  const auto from_dir = ExtractRootSift(dir.path);
  ASSERT_FALSE(from_dir.ok());
  EXPECT_THAT(from_dir.status().message(), HasSubstr(dir.path));
}

}  // namespace
}  // namespace cpfloc
