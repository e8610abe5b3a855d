// MarkRegionPoints and KeepPriorRegionMatches: the wider tau applies to the prior region's points
// only, and only as far as the region's matches stay within the whole map's count at tau.
#include "filtering/prior_region_matching.h"

#include <gtest/gtest.h>

#include "matching/view_fixtures.h"

namespace cpfloc {
namespace {

constexpr auto At = testing::MatchAt;

// Points 0-3 are seen by image 0 (inside the prior), points 4-7 by image 1 (outside); point 8 by
// both.
testing::VisibilityFixture Scene() {
  return testing::VisibilityFixture({{0}, {0}, {0}, {0}, {1}, {1}, {1}, {1}, {1, 0}}, 2);
}

// The region of `allowed` over Scene(), marked through the image -> point index.
std::vector<uint64_t> Region(const testing::VisibilityFixture& visibility, const std::vector<uint8_t>& allowed) {
  std::vector<uint64_t> region;
  MarkRegionPoints(ImagePointIndex::Build(visibility.view), allowed, visibility.view.num_points, region);
  return region;
}

TEST(PriorRegionMatchingTest, MarksThePointsTheAllowedImagesSeeByEitherDirection) {
  const auto visibility = Scene();
  const std::vector<uint8_t> allowed = {1, 0};
  const std::vector<uint64_t> region = Region(visibility, allowed);
  ASSERT_EQ(region.size(), 1u);
  EXPECT_EQ(region[0], 0b100001111u);  // points 0-3 and 8
  std::vector<uint64_t> from_visibility = {~0ull, ~0ull};  // cleared and resized first
  MarkRegionPoints(visibility.view, allowed, from_visibility);
  EXPECT_EQ(from_visibility, region);
  for (uint32_t p = 0; p < 9; ++p) EXPECT_EQ(IsRegionPoint(region, p), p < 4 || p == 8) << p;
  EXPECT_FALSE(IsRegionPoint(region, 64));  // beyond the bits: outside
  EXPECT_EQ(Region(visibility, {0, 1})[0], 0b111110000u);
  EXPECT_EQ(Region(visibility, {0, 0})[0], 0u);
}

TEST(PriorRegionMatchingTest, WidensInsideTheRegionWithinTheMapsBudgetAtTau) {
  const auto visibility = Scene();
  const std::vector<uint8_t> allowed = {1, 0};
  // At tau = 10 the map has 4 matches (budget 4); the region holds 1 of them (point 0).
  std::vector<Match> matches = {At(0, 0, 5),  At(1, 4, 6),  At(2, 5, 9),  At(3, 6, 10),
                                At(4, 1, 11), At(5, 8, 12), At(6, 7, 12), At(7, 2, 13),
                                At(8, 3, 14)};
  PriorRegionMatchingScratch scratch;
  const uint32_t tau = KeepPriorRegionMatches(Region(visibility, allowed), 10, 8, scratch, matches);
  // Region counts: 1 at <= 10, +1 at 11 (point 1), +1 at 12 (point 8, seen by image 0 too), +1 at
  // 13 (point 2) = 4 = the budget; 14 would make 5.
  EXPECT_EQ(tau, 13u);
  ASSERT_EQ(matches.size(), 7u);
  for (const Match& m : matches) {
    EXPECT_TRUE(m.hamming_distance <= 10 || m.point_id == 1 || m.point_id == 8 || m.point_id == 2)
        << "point " << m.point_id << " at h " << m.hamming_distance;
    EXPECT_NE(m.point_id, 7u);  // outside the region at h 12 > tau
    EXPECT_NE(m.point_id, 3u);  // inside, but beyond the budget
  }
  // The order of the kept matches is the input's.
  EXPECT_EQ(matches.front().point_id, 0u);
  EXPECT_EQ(matches.back().point_id, 2u);
}

TEST(PriorRegionMatchingTest, SlackCapsTheWideningAndZeroSlackKeepsTau) {
  const auto visibility = Scene();
  const std::vector<uint8_t> allowed = {1, 0};
  const std::vector<Match> input = {At(0, 4, 1), At(1, 5, 2), At(2, 6, 3), At(3, 7, 4),
                                    At(4, 0, 6), At(5, 1, 7), At(6, 2, 9)};
  PriorRegionMatchingScratch scratch;
  std::vector<Match> matches = input;
  // Budget 4 at tau = 4, the region has none there: slack 3 allows up to 7 (points 0 and 1).
  const std::vector<uint64_t> region = Region(visibility, allowed);
  EXPECT_EQ(KeepPriorRegionMatches(region, 4, 3, scratch, matches), 7u);
  EXPECT_EQ(matches.size(), 6u);
  matches = input;
  EXPECT_EQ(KeepPriorRegionMatches(region, 4, 0, scratch, matches), 4u);
  EXPECT_EQ(matches.size(), 4u);
  // No allowed image: nothing is in the region, tau stays and the wider matches go.
  matches = input;
  EXPECT_EQ(KeepPriorRegionMatches(Region(visibility, {0, 0}), 4, 3, scratch, matches), 7u);  // widening is free when the region is empty ...
  EXPECT_EQ(matches.size(), 4u);  // ... and keeps nothing beyond tau
}

// Matches limited to the region at every distance no longer show the whole map's count at tau:
// the budget is then given (the matcher's count before its region filter).
TEST(PriorRegionMatchingTest, GivenMapBudgetReplacesTheCountOfTheMatches) {
  const auto visibility = Scene();
  const std::vector<uint64_t> region = Region(visibility, {1, 0});
  // Region points only (0-3 and 8): 1 at <= tau = 10, then one each at 11, 12, 13, 14.
  const std::vector<Match> input = {At(0, 0, 5), At(1, 1, 11), At(2, 8, 12), At(3, 2, 13), At(4, 3, 14)};
  PriorRegionMatchingScratch scratch;
  std::vector<Match> matches = input;
  // Counted from the matches the budget would be 1: no widening.
  EXPECT_EQ(KeepPriorRegionMatches(region, 10, 8, scratch, matches), 10u);
  EXPECT_EQ(matches.size(), 1u);
  // The map held 3 matches at tau: the region may grow to 3 (h 11 and 12).
  matches = input;
  EXPECT_EQ(KeepPriorRegionMatches(region, 10, 8, scratch, matches, size_t{3}), 12u);
  EXPECT_EQ(matches.size(), 3u);
}

}  // namespace
}  // namespace cpfloc
