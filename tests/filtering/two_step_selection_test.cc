#include "filtering/two_step_selection.h"

#include <gtest/gtest.h>

#include <cmath>

#include "matching/view_fixtures.h"

namespace cpfloc {
namespace {

using testing::VisibilityFixture;

TEST(SelectTwoStep, HandComputedPromotion) {
  // Top-k images 0 and 1; image 2 is not top-k. p0 {0}, p1 {0}, p2 {0,1}, p3 {1,2}, p4 {0,1}.
  VisibilityFixture vis({{0}, {0}, {0, 1}, {1, 2}, {0, 1}}, 3);
  const double e[5] = {1.0, 0.9, 0.2, 0.5, 0.85};
  std::vector<Match> pool(5);
  for (uint32_t i = 0; i < 5; ++i) {
    pool[i].query_index = i;
    pool[i].point_id = i;
    pool[i].score = pool[i].updated_score = e[i];
  }
  const std::vector<ImageVote> top_k = {{0, 3, 2.0}, {1, 3, 1.0}};
  const std::vector<uint32_t> vc = {0, 1, 2, 3, 4};
  // alpha 0.8: VFC = {m0, m1, m4}, VNFC = {m2, m3}.
  // image 0 sees p0, p1, p2, p4: w_VFC = 3, w_VNFC = 1. image 1 sees p2, p3, p4: 1 and 2.
  // E'(m2) = 0.2 + 0.4 ln(1 + 3/1) + 0.4 ln(1 + 1/2) = 0.2 + 0.554518 + 0.162186 = 0.916704
  //   >= 0.8: VFC-I.
  // E'(m3) = 0.5 + 0.4 ln(1 + 1/2) = 0.662186 < 0.8 (image 2 sees p3 but is not top-k).
  TwoStepScratch scratch;
  TwoStepSelection sel;
  SelectTwoStep(pool, vis.view, top_k, vc, 0.8, scratch, sel);
  EXPECT_EQ(sel.vfc, (std::vector<uint32_t>{0, 1, 4}));
  EXPECT_EQ(sel.vnfc, (std::vector<uint32_t>{2, 3}));
  EXPECT_EQ(sel.vfc_inferred, (std::vector<uint32_t>{2}));
  ASSERT_EQ(sel.image_counts.size(), 2u);
  EXPECT_EQ(sel.image_counts[0].image_id, 0u);
  EXPECT_EQ(sel.image_counts[0].num_vfc, 3u);
  EXPECT_EQ(sel.image_counts[0].num_vnfc, 1u);
  EXPECT_EQ(sel.image_counts[1].num_vfc, 1u);
  EXPECT_EQ(sel.image_counts[1].num_vnfc, 2u);
  EXPECT_NEAR(pool[2].updated_score, 0.2 + 0.4 * std::log(4.0) + 0.4 * std::log(1.5), 1e-12);
  EXPECT_NEAR(pool[2].updated_score, 0.916704, 1e-6);
  EXPECT_NEAR(pool[3].updated_score, 0.662186, 1e-6);
  EXPECT_DOUBLE_EQ(pool[0].updated_score, 1.0);
  EXPECT_DOUBLE_EQ(pool[2].score, 0.2);  // E itself is untouched

  // Only image 1 in d(k): E'(m2) = 0.2 + 0.4 ln(1.5) = 0.362186 -> no VFC-I.
  SelectTwoStep(pool, vis.view, std::vector<ImageVote>{{1, 3, 1.0}}, std::vector<uint32_t>{2, 3, 4},
                0.8, scratch, sel);
  EXPECT_TRUE(sel.vfc_inferred.empty());
  EXPECT_NEAR(pool[2].updated_score, 0.362186, 1e-6);
}

TEST(SelectTwoStep, NoVfcMeansNoPromotion) {
  VisibilityFixture vis({{0}, {0}}, 1);
  std::vector<Match> pool(2);
  pool[0].point_id = 0;
  pool[1].point_id = 1;
  pool[0].score = pool[0].updated_score = 0.5;
  pool[1].score = pool[1].updated_score = 0.7;
  TwoStepScratch scratch;
  TwoStepSelection sel;
  // ln(1 + 0/2) = 0.
  SelectTwoStep(pool, vis.view, std::vector<ImageVote>{{0, 3, 1.0}}, std::vector<uint32_t>{0, 1},
                0.8, scratch, sel);
  EXPECT_TRUE(sel.vfc.empty());
  EXPECT_TRUE(sel.vfc_inferred.empty());
  EXPECT_DOUBLE_EQ(pool[1].updated_score, 0.7);
}

TEST(SelectAllVisibilityConfident, BaselineTakesEveryVcMatch) {
  TwoStepSelection sel;
  SelectAllVisibilityConfident(std::vector<uint32_t>{3, 5, 8}, sel);
  EXPECT_EQ(sel.vfc, (std::vector<uint32_t>{3, 5, 8}));
  EXPECT_TRUE(sel.vnfc.empty());
  EXPECT_TRUE(sel.vfc_inferred.empty());
}

}  // namespace
}  // namespace cpfloc
