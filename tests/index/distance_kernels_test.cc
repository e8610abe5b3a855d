#include "index/distance_kernels.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

#include "index/centroid_panels.h"

namespace cpfloc::index_internal {
namespace {

std::vector<float> RandomValues(size_t n, std::mt19937& rng) {
  std::uniform_int_distribution<int> value(0, 255);
  std::vector<float> out(n);
  for (float& v : out) v = static_cast<float>(value(rng));
  return out;
}

TEST(DistanceKernelsTest, PortableScoreTileMatchesDoubleReference) {
  std::mt19937 rng(1);
  const uint32_t num_centroids = 21;  // not a multiple of 8: exercises padding
  const std::vector<float> centroids = RandomValues(num_centroids * kDim, rng);
  const uint32_t groups[2] = {0, num_centroids};
  const CentroidPanels panels(centroids, groups);
  const std::vector<float> queries = RandomValues(3 * kDim, rng);
  const float* pointers[3] = {queries.data(), queries.data() + kDim, queries.data() + 2 * kDim};
  const uint32_t slots = panels.group_num_panels(0) * kPanelWidth;
  std::vector<float> scores(3 * slots);
  PortableKernels().score_tile(pointers, 3, panels.group_panels(0), panels.group_num_panels(0),
                               panels.group_norms(0), -2.0f, scores.data(), slots);
  for (int q = 0; q < 3; ++q) {
    for (uint32_t c = 0; c < slots; ++c) {
      if (c >= num_centroids) {
        EXPECT_GE(scores[q * slots + c], 1e29f) << "padding slot must never win";
        continue;
      }
      double norm = 0, dot = 0;
      for (int d = 0; d < kDim; ++d) {
        norm += double(centroids[c * kDim + d]) * centroids[c * kDim + d];
        dot += double(centroids[c * kDim + d]) * queries[q * kDim + d];
      }
      EXPECT_NEAR(scores[q * slots + c], norm - 2 * dot, 1e-5 * (norm + 2 * dot));
    }
  }
}

TEST(DistanceKernelsTest, Avx2AndPortableAgree) {
  const Kernels* avx2 = Avx2Kernels();
  if (avx2 == nullptr) GTEST_SKIP() << "CPU without AVX2/FMA";
  const Kernels& portable = PortableKernels();
  std::mt19937 rng(2);
  for (uint32_t num_centroids : {1u, 8u, 13u, 16u, 100u}) {
    const std::vector<float> centroids = RandomValues(num_centroids * kDim, rng);
    const uint32_t groups[2] = {0, num_centroids};
    const CentroidPanels panels(centroids, groups);
    const uint32_t slots = panels.group_num_panels(0) * kPanelWidth;
    for (int num_queries = 1; num_queries <= kMaxTileQueries; ++num_queries) {
      const std::vector<float> queries = RandomValues(num_queries * kDim, rng);
      const float* pointers[kMaxTileQueries];
      for (int q = 0; q < num_queries; ++q) pointers[q] = queries.data() + q * kDim;
      for (const bool with_norms : {true, false}) {
        const float* norms = with_norms ? panels.group_norms(0) : nullptr;
        const float scale = with_norms ? -2.0f : 1.0f;
        std::vector<float> a(num_queries * slots), b(num_queries * slots);
        avx2->score_tile(pointers, num_queries, panels.group_panels(0),
                         panels.group_num_panels(0), norms, scale, a.data(), slots);
        portable.score_tile(pointers, num_queries, panels.group_panels(0),
                            panels.group_num_panels(0), norms, scale, b.data(), slots);
        for (size_t i = 0; i < a.size(); ++i) {
          // Both sum 128 products of values <= 255^2 in float: relative rounding <= 128 * 2^-24.
          EXPECT_NEAR(a[i], b[i], 1e-5 * (std::fabs(b[i]) + 128.0 * 255 * 255))
              << num_centroids << " centroids, " << num_queries << " queries, slot " << i;
        }
        for (int q = 0; q < num_queries; ++q) {
          // Arg-min is exact on identical input.
          EXPECT_EQ(avx2->arg_min(b.data() + q * slots, slots),
                    portable.arg_min(b.data() + q * slots, slots));
        }
      }
    }
  }
}

TEST(DistanceKernelsTest, ArgMinTakesFirstOfTiesAndAgrees) {
  std::mt19937 rng(3);
  std::uniform_int_distribution<int> small(0, 5);
  for (uint32_t count : {1u, 7u, 8u, 15u, 16u, 17u, 33u, 104u}) {
    for (int trial = 0; trial < 20; ++trial) {
      std::vector<float> values(count);
      for (float& v : values) v = static_cast<float>(small(rng));  // many ties
      uint32_t expected = 0;
      for (uint32_t i = 1; i < count; ++i) {
        if (values[i] < values[expected]) expected = i;
      }
      EXPECT_EQ(PortableKernels().arg_min(values.data(), count), expected);
      if (Avx2Kernels() != nullptr) {
        EXPECT_EQ(Avx2Kernels()->arg_min(values.data(), count), expected) << count;
      }
    }
  }
}

TEST(DistanceKernelsTest, PackGreaterSetsBitIOfWordIOver64) {
  std::vector<float> values(128), thresholds(128, 0.0f);
  for (int i = 0; i < 128; ++i) values[i] = (i % 3 == 0) ? 1.0f : (i % 3 == 1 ? -1.0f : 0.0f);
  uint64_t expected[2] = {0, 0};
  for (int i = 0; i < 128; ++i) {
    if (i % 3 == 0) expected[i / 64] |= uint64_t{1} << (i % 64);
  }
  for (const Kernels* kernels : {&PortableKernels(), Avx2Kernels()}) {
    if (kernels == nullptr) continue;
    uint64_t out[2] = {~0ull, ~0ull};
    kernels->pack_greater(values.data(), thresholds.data(), 128, out);
    EXPECT_EQ(out[0], expected[0]);
    EXPECT_EQ(out[1], expected[1]);
  }
}

}  // namespace
}  // namespace cpfloc::index_internal
