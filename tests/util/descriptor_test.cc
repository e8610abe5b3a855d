#include "util/descriptor.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

#include "colmap/database.h"
#include "test_support/datasets.h"

namespace cpfloc {
namespace {

TEST(RootSiftTest, MatchesDefinition) {
  float sift[kDescriptorDim] = {};
  sift[0] = 3.0f;
  sift[1] = 1.0f;  // L1 = 4: sqrt(3/4) = 0.8660, sqrt(1/4) = 0.5
  uint8_t root[kDescriptorDim];
  SiftToRootSift(sift, root);
  EXPECT_EQ(root[0], 255);  // 512 * 0.866 = 443 -> capped at 255
  EXPECT_EQ(root[1], 255);  // 512 * 0.5 = 256 -> capped
  EXPECT_EQ(root[2], 0);

  std::vector<float> flat(kDescriptorDim, 1.0f);  // uniform: sqrt(1/128) * 512 = 45.25 -> 45
  SiftToRootSift(flat.data(), root);
  for (int i = 0; i < kDescriptorDim; ++i) EXPECT_EQ(root[i], 45);

  const std::vector<float> zero(kDescriptorDim, 0.0f);
  SiftToRootSift(zero.data(), root);
  for (int i = 0; i < kDescriptorDim; ++i) EXPECT_EQ(root[i], 0);
}

// Real RootSIFT from the castle database, and the same descriptors turned back into COLMAP's
// uint8 L2 SIFT: the detector tells them apart, and converting the SIFT back gives RootSIFT close
// to the original.
TEST(DescriptorKindTest, DetectsRealRootSiftAndSift) {
  CPFLOC_REQUIRE_DATASET(dataset, "strecha_castle_p30");
  auto db = colmap::FeatureDatabase::OpenReadOnly(dataset + "/map/database.db");
  ASSERT_TRUE(db.ok()) << db.status().ToString();
  auto images = (*db)->ReadImages();
  ASSERT_TRUE(images.ok());
  auto descriptors = (*db)->ReadDescriptors(images->front().image_id);
  ASSERT_TRUE(descriptors.ok()) << descriptors.status().ToString();
  const size_t n = std::min<size_t>(descriptors->num_descriptors, 2000);
  ASSERT_GT(n, 100u);
  const std::span<const uint8_t> root(descriptors->data.data(), n * kDescriptorDim);
  EXPECT_EQ(DetectDescriptorKind(root, n), DescriptorKind::kRootSift);

  std::vector<uint8_t> sift(n * kDescriptorDim);
  for (size_t d = 0; d < n; ++d) {
    double squares[kDescriptorDim], norm = 0.0;
    for (int i = 0; i < kDescriptorDim; ++i) {
      const double v = root[d * kDescriptorDim + i] / 512.0;
      squares[i] = v * v;
      norm += squares[i] * squares[i];
    }
    norm = std::sqrt(norm);
    for (int i = 0; i < kDescriptorDim; ++i) {
      sift[d * kDescriptorDim + i] = static_cast<uint8_t>(
          std::min(255.0, std::round(512.0 * squares[i] / std::max(norm, 1e-12))));
    }
  }
  EXPECT_EQ(DetectDescriptorKind(sift, n), DescriptorKind::kSift);

  // Round trip: SIFT -> RootSIFT recovers the stored values up to the uint8 quantisation.
  double total_abs = 0.0;
  uint8_t converted[kDescriptorDim];
  for (size_t d = 0; d < n; ++d) {
    SiftToRootSift(&sift[d * kDescriptorDim], converted);
    for (int i = 0; i < kDescriptorDim; ++i) total_abs += std::abs(converted[i] - root[d * kDescriptorDim + i]);
  }
  EXPECT_LT(total_abs / (n * kDescriptorDim), 2.0);
}

}  // namespace
}  // namespace cpfloc
