// ImagePointIndex: the inverse of the visibility graph, with the 16-bit gap codes and their
// escape for gaps that do not fit.
#include "model/image_point_index.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <random>
#include <vector>

#include "matching/view_fixtures.h"

namespace cpfloc {
namespace {

using Visibility = testing::VisibilityFixture;  // uint32 image ids

std::vector<uint32_t> PointsOf(const ImagePointIndex& index, uint32_t image) {
  std::vector<uint32_t> points;
  index.ForEachPoint(image, [&](uint32_t p) { points.push_back(p); });
  return points;
}

TEST(ImagePointIndexTest, ListsEveryImagesPointsInAscendingOrder) {
  // Image 2 sees nothing; point 3 is seen by no image.
  const Visibility v({{0}, {0, 1}, {1}, {}, {3, 0}}, 4);
  const ImagePointIndex index = ImagePointIndex::Build(v.view);
  ASSERT_EQ(index.num_images(), 4u);
  EXPECT_EQ(PointsOf(index, 0), (std::vector<uint32_t>{0, 1, 4}));
  EXPECT_EQ(PointsOf(index, 1), (std::vector<uint32_t>{1, 2}));
  EXPECT_TRUE(PointsOf(index, 2).empty());
  EXPECT_EQ(PointsOf(index, 3), (std::vector<uint32_t>{4}));
}

TEST(ImagePointIndexTest, GapsBeyondSixteenBitsUseTheEscape) {
  // Points 0, 65535 (gap exactly the escape value), 65536, 200000 and 200001 of image 0; image 1
  // sees only point 131071 (its first gap needs the escape too).
  std::vector<std::vector<uint32_t>> point_images(200002);
  for (uint32_t p : {0u, 65535u, 65536u, 200000u, 200001u}) point_images[p] = {0};
  point_images[131071] = {1};
  const Visibility v(point_images, 2);
  const ImagePointIndex index = ImagePointIndex::Build(v.view);
  EXPECT_EQ(PointsOf(index, 0), (std::vector<uint32_t>{0, 65535, 65536, 200000, 200001}));
  EXPECT_EQ(PointsOf(index, 1), (std::vector<uint32_t>{131071}));
  // 6 observations; 3 of them escaped (65535, 200000, 131071) at 3 codes each.
  EXPECT_EQ(index.num_codes(), 3u * 3u + 3u);
}

TEST(ImagePointIndexTest, RandomGraphInvertsExactly) {
  std::mt19937 rng(7);
  const uint32_t num_images = 50;
  std::vector<std::vector<uint32_t>> point_images(300000);
  std::vector<std::vector<uint32_t>> expected(num_images);
  for (uint32_t p = 0; p < point_images.size(); ++p) {
    // Sparse points late in the id range make large gaps for some images.
    if (p > 100000 && rng() % 50 != 0) continue;
    const uint32_t track = rng() % 4;
    for (uint32_t k = 0; k < track; ++k) {
      const uint32_t image = rng() % num_images;
      if (std::find(point_images[p].begin(), point_images[p].end(), image) != point_images[p].end()) continue;
      point_images[p].push_back(image);
      expected[image].push_back(p);
    }
  }
  const Visibility v(point_images, num_images);
  const ImagePointIndex index = ImagePointIndex::Build(v.view);
  size_t observations = 0;
  for (uint32_t image = 0; image < num_images; ++image) {
    EXPECT_EQ(PointsOf(index, image), expected[image]) << "image " << image;
    observations += expected[image].size();
  }
  // One 2-byte code per observation: no gap here reaches 65,535.
  EXPECT_EQ(index.num_codes(), observations);
}

TEST(ImagePointIndexTest, EmptyVisibilityGivesNoImages) {
  const Visibility v({}, 0);
  const ImagePointIndex index = ImagePointIndex::Build(v.view);
  EXPECT_EQ(index.num_images(), 0u);
}

}  // namespace
}  // namespace cpfloc
