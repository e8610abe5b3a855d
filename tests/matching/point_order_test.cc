#include "matching/point_order.h"

#include <algorithm>
#include <random>
#include <vector>

#include <gtest/gtest.h>

namespace cpfloc {
namespace {

// The keys are the (point, index) pairs of the input, in the order std::stable_sort by point
// gives, whatever the id range (1, 2 or 3 radix passes of 11 or 12 bits; point 0 alone: none).
TEST(SortMatchesByPoint, EqualsAStableSortByPointForEveryIdWidth) {
  std::mt19937 random(11);
  std::vector<uint64_t> keys, buffer;
  for (const uint32_t max_point : {0u, 1500u, 3'000'000u, 10'000'000u, 0xFFFFFFFFu}) {
    std::uniform_int_distribution<uint32_t> point(0, max_point);
    std::vector<Match> matches(5000);
    for (size_t i = 0; i < matches.size(); ++i) {
      // Repeated points (the runs the ratio test sums): a quarter of the ids drawn from 20 values.
      matches[i].point_id = i % 4 == 0 ? point(random) % 20 : point(random);
    }
    SortMatchesByPoint(matches, &keys, &buffer);
    std::vector<size_t> expected(matches.size());
    for (size_t i = 0; i < expected.size(); ++i) expected[i] = i;
    std::stable_sort(expected.begin(), expected.end(),
                     [&](size_t a, size_t b) { return matches[a].point_id < matches[b].point_id; });
    ASSERT_EQ(keys.size(), matches.size());
    for (size_t k = 0; k < keys.size(); ++k) {
      ASSERT_EQ(KeyMatch(keys[k]), expected[k]) << "max point " << max_point << " at " << k;
      ASSERT_EQ(KeyPoint(keys[k]), matches[expected[k]].point_id);
    }
  }
  SortMatchesByPoint({}, &keys, &buffer);
  EXPECT_TRUE(keys.empty());
}

}  // namespace
}  // namespace cpfloc
