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

// A kept subsequence's keys (KeepSortedKeys) equal sorting the compacted matches afresh.
TEST(SortMatchesByPoint, KeptKeysEqualSortingTheKeptMatches) {
  std::mt19937 random(12);
  std::vector<Match> matches(3000);
  for (Match& m : matches) m.point_id = random() % 700;  // many repeated points
  std::vector<uint64_t> keys, buffer, kept_keys, expected;
  SortMatchesByPoint(matches, &keys, &buffer);
  for (const int keep_percent : {0, 37, 100}) {
    std::vector<uint32_t> kept_from, old_to_new;
    std::vector<Match> kept;
    for (size_t i = 0; i < matches.size(); ++i) {
      if (static_cast<int>(random() % 100) < keep_percent) {
        kept_from.push_back(static_cast<uint32_t>(i));
        kept.push_back(matches[i]);
      }
    }
    KeepSortedKeys(keys, kept_from, &old_to_new, &kept_keys);
    SortMatchesByPoint(kept, &expected, &buffer);
    EXPECT_EQ(kept_keys, expected) << keep_percent << " % kept";
  }
}

}  // namespace
}  // namespace cpfloc
