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
  SelectVisibilityMatches(pool, vis.view, ranked, 1, 2, scratch, sel);
  ASSERT_EQ(sel.top_k_images.size(), 1u);
  EXPECT_EQ(sel.top_k_images[0].image_id, 2u);
  ASSERT_EQ(sel.top_k1_images.size(), 2u);
  EXPECT_EQ(sel.confident, (std::vector<uint32_t>{2, 3}));
  EXPECT_EQ(sel.pool, (std::vector<uint32_t>{0, 2, 3}));
  // k = 20, k1 = 100 > 3 ranked images: all ranked images taken; p4 (image 3) stays out.
  SelectVisibilityMatches(pool, vis.view, ranked, 20, 100, scratch, sel);
  EXPECT_EQ(sel.top_k_images.size(), 3u);
  EXPECT_EQ(sel.top_k1_images.size(), 3u);
  EXPECT_EQ(sel.confident, (std::vector<uint32_t>{0, 1, 2, 3}));
  EXPECT_EQ(sel.pool, (std::vector<uint32_t>{0, 1, 2, 3}));
  // The scratch was reset: with only image 1 ranked, only p1 is selected.
  SelectVisibilityMatches(pool, vis.view, std::vector<ImageVote>{{1, 3, 1.0}}, 1, 1, scratch, sel);
  EXPECT_EQ(sel.confident, (std::vector<uint32_t>{1}));
  // No ranked image: nothing selected.
  SelectVisibilityMatches(pool, vis.view, {}, 20, 100, scratch, sel);
  EXPECT_TRUE(sel.confident.empty());
  EXPECT_TRUE(sel.pool.empty());
  EXPECT_TRUE(sel.top_k_images.empty());
}

}  // namespace
}  // namespace cpfloc
