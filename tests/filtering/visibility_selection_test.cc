#include "filtering/visibility_selection.h"

#include <gtest/gtest.h>

#include "matching/view_fixtures.h"

namespace cpfloc {
namespace {

using testing::VisibilityFixture;

TEST(SelectVisibilityMatches, TopKAndTopK1) {
  // p0 {0}, p1 {1}, p2 {2}, p3 {0,2}, p4 {3}; ranked images 2, 0, 1 (image 3 unranked).
  VisibilityFixture vis({{0}, {1}, {2}, {0, 2}, {3}}, 4);
  std::vector<Match> pool(5);
  for (uint32_t i = 0; i < 5; ++i) pool[i].point_id = i;
  const std::vector<ImageVote> ranked = {{2, 5, 3.0}, {0, 4, 2.0}, {1, 3, 1.0}};
  VisibilityScratch scratch;
  VisibilitySelection sel;
  // k = 1, k1 = 2: d(k) = {2} -> VC = {p2, p3}; d(k1) = {2, 0} -> pool = {p0, p2, p3}.
  SelectVisibilityMatches(pool, vis.view, ranked, 1, 2, 0.0, scratch, sel);
  ASSERT_EQ(sel.top_k_images.size(), 1u);
  EXPECT_EQ(sel.top_k_images[0].image_id, 2u);
  ASSERT_EQ(sel.top_k1_images.size(), 2u);
  EXPECT_EQ(sel.confident, (std::vector<uint32_t>{2, 3}));
  EXPECT_EQ(sel.pool, (std::vector<uint32_t>{0, 2, 3}));
  // k = 20, k1 = 100 > 3 ranked images: all ranked images taken; p4 (image 3) stays out.
  SelectVisibilityMatches(pool, vis.view, ranked, 20, 100, 0.0, scratch, sel);
  EXPECT_EQ(sel.top_k_images.size(), 3u);
  EXPECT_EQ(sel.top_k1_images.size(), 3u);
  EXPECT_EQ(sel.confident, (std::vector<uint32_t>{0, 1, 2, 3}));
  EXPECT_EQ(sel.pool, (std::vector<uint32_t>{0, 1, 2, 3}));
  // The scratch was reset: with only image 1 ranked, only p1 is selected.
  SelectVisibilityMatches(pool, vis.view, std::vector<ImageVote>{{1, 3, 1.0}}, 1, 1, 0.0, scratch, sel);
  EXPECT_EQ(sel.confident, (std::vector<uint32_t>{1}));
  // No ranked image: nothing selected.
  SelectVisibilityMatches(pool, vis.view, {}, 20, 100, 0.0, scratch, sel);
  EXPECT_TRUE(sel.confident.empty());
  EXPECT_TRUE(sel.pool.empty());
  EXPECT_TRUE(sel.top_k_images.empty());
}


TEST(SelectVisibilityMatches, ImageDistanceRuleSkipsTopKImagesButKeepsThePool) {
  // Same visibility as above; image 2 (rank 0) has votes averaging h = 20, image 0 h = 10.
  VisibilityFixture vis({{0}, {1}, {2}, {0, 2}, {3}}, 4);
  std::vector<Match> pool(5);
  for (uint32_t i = 0; i < 5; ++i) pool[i].point_id = i;
  const std::vector<ImageVote> ranked = {{2, 5, 3.0, 20.0}, {0, 4, 2.0, 10.0}, {1, 3, 1.0, 5.0}};
  VisibilityScratch scratch;
  VisibilitySelection sel;
  // k = 2, threshold 15: image 2 is skipped (and not replaced by image 1): d(k) = {0}, VC =
  // {p0, p3} (p3 through image 0), p2 only in the pool; d(k1) = {2, 0, 1} unchanged.
  SelectVisibilityMatches(pool, vis.view, ranked, 2, 3, 15.0, scratch, sel);
  ASSERT_EQ(sel.top_k_images.size(), 1u);
  EXPECT_EQ(sel.top_k_images[0].image_id, 0u);
  EXPECT_EQ(sel.num_top_k_skipped, 1u);
  EXPECT_EQ(sel.confident, (std::vector<uint32_t>{0, 3}));
  EXPECT_EQ(sel.pool, (std::vector<uint32_t>{0, 1, 2, 3}));
  // Threshold 0 is off; 20 is not above 20 (the rule is "above"): nothing skipped.
  for (const double threshold : {0.0, 20.0}) {
    SelectVisibilityMatches(pool, vis.view, ranked, 2, 3, threshold, scratch, sel);
    EXPECT_EQ(sel.num_top_k_skipped, 0u) << threshold;
    EXPECT_EQ(sel.confident, (std::vector<uint32_t>{0, 2, 3})) << threshold;
  }
  // Only top-k images are checked: image 1 (h 5) is rank 2 >= k; a threshold of 1 skips both
  // top-k images and leaves VC empty, the pool whole.
  SelectVisibilityMatches(pool, vis.view, ranked, 2, 3, 1.0, scratch, sel);
  EXPECT_EQ(sel.num_top_k_skipped, 2u);
  EXPECT_TRUE(sel.confident.empty());
  EXPECT_EQ(sel.pool, (std::vector<uint32_t>{0, 1, 2, 3}));
}

}  // namespace
}  // namespace cpfloc
