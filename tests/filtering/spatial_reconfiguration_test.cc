#include "filtering/spatial_reconfiguration.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <numeric>

namespace cpfloc {
namespace {

TEST(ComputeQsrQuotas, LargestRemaindersSumToTheBudget) {
  // N_b = 16, 4, 1 in bins 0, 1, 5: sqrt 4, 2, 1, sum 7.
  // R_b N = 400/7 = 57.143, 200/7 = 28.571, 100/7 = 14.286 -> floors 57 + 28 + 14 = 99;
  // the one slot left goes to the largest fraction (bin 1: .571) -> 57, 29, 14.
  std::vector<uint32_t> counts(16, 0);
  counts[0] = 16;
  counts[1] = 4;
  counts[5] = 1;
  std::vector<double> remainders;
  std::vector<uint32_t> order, quotas;
  ComputeQsrQuotas(counts, 100, remainders, order, quotas);
  EXPECT_EQ(quotas[0], 57u);
  EXPECT_EQ(quotas[1], 29u);
  EXPECT_EQ(quotas[5], 14u);
  EXPECT_EQ(std::accumulate(quotas.begin(), quotas.end(), 0u), 100u);
  for (size_t b = 0; b < 16; ++b) {
    if (counts[b] == 0) {
      EXPECT_EQ(quotas[b], 0u) << "empty bin " << b;
    }
  }
}

TEST(ComputeQsrQuotas, TiesGoToTheLowerBinAndExactQuotasStay) {
  // Three bins of one match: 33.33 each -> 33 * 3 = 99, the tie for the last slot -> bin 0.
  std::vector<double> remainders;
  std::vector<uint32_t> order, quotas;
  ComputeQsrQuotas(std::vector<uint32_t>{0, 1, 1, 1}, 100, remainders, order, quotas);
  EXPECT_EQ(quotas, (std::vector<uint32_t>{0, 34, 33, 33}));
  // Four bins of 9: sqrt 3 each, exactly 25 each.
  ComputeQsrQuotas(std::vector<uint32_t>{9, 9, 9, 9}, 100, remainders, order, quotas);
  EXPECT_EQ(quotas, (std::vector<uint32_t>{25, 25, 25, 25}));
  // Nothing to select: all 0.
  ComputeQsrQuotas(std::vector<uint32_t>{0, 0}, 100, remainders, order, quotas);
  EXPECT_EQ(quotas, (std::vector<uint32_t>{0, 0}));
}

// A 400 x 400 image in 4 x 4 bins of 100 px; bin = row * 4 + column.
class QsrTest : public ::testing::Test {
 protected:
  void Add(float x, float y, double e, double e_updated) {
    Match m;
    m.query_index = static_cast<uint32_t>(pool_.size());
    m.point_id = 1000 + m.query_index;
    m.score = e;
    m.updated_score = e_updated;
    pool_.push_back(m);
    keypoints_.push_back(x);
    keypoints_.push_back(y);
  }
  void SetUp() override {
    Add(10, 10, 2.0, 2.0);     // 0: VFC, bin 0
    Add(20, 20, 1.5, 1.5);     // 1: VFC, bin 0
    Add(30, 30, 1.0, 1.0);     // 2: VFC, bin 0
    Add(40, 40, 0.5, 0.95);    // 3: VFC-I, bin 0
    Add(350, 10, 0.4, 0.9);    // 4: VFC-I, bin 3
    Add(399.9f, 99, 0.3, 0.85);// 5: VFC-I, bin 3
    options_.qsr_budget = 4;
  }
  std::vector<Match> pool_;
  std::vector<float> keypoints_;
  const std::vector<uint32_t> vfc_ = {0, 1, 2};
  const std::vector<uint32_t> vfc_inferred_ = {3, 4, 5};
  CascadeOptions options_;
  QsrScratch scratch_;
  QsrSelection selection_;
};

TEST_F(QsrTest, FillsQuotasWithVfcThenTopsUpWithVfcInferred) {
  // N_b: bin 0 = 4, bin 3 = 2. N = 4: 4*2/(2+1.414) = 2.343, 4*1.414/3.414 = 1.657 -> floors
  // 2 + 1, the last slot to bin 3 (.657 > .343): quotas 2, 2.
  // VFC pass: bin 0 takes m0 (2.0), m1 (1.5); N_VFC = 2. beta 0.5 -> floor(1.0) = 1 VFC-I.
  // VFC-I by E': m3 (0.95) is in full bin 0, skipped; m4 (0.9) fills bin 3; budget used.
  options_.inferred_ratio = 0.5;
  ASSERT_TRUE(SelectWithSpatialReconfiguration(pool_, vfc_, vfc_inferred_, keypoints_, 400, 400,
                                               options_, scratch_, selection_)
                  .ok());
  EXPECT_EQ(selection_.selected, (std::vector<uint32_t>{0, 1, 4}));
  EXPECT_EQ(selection_.num_vfc, 2u);
  EXPECT_EQ(selection_.num_vfc_inferred, 1u);
  EXPECT_EQ(selection_.bin_matches[0], 4u);
  EXPECT_EQ(selection_.bin_matches[3], 2u);
  EXPECT_EQ(selection_.bin_quotas[0], 2u);
  EXPECT_EQ(selection_.bin_quotas[3], 2u);
  EXPECT_EQ(selection_.bin_selected[0], 2u);
  EXPECT_EQ(selection_.bin_selected[3], 1u);

  // beta 1.0: budget 2 -> m4 and m5 fill bin 3.
  options_.inferred_ratio = 1.0;
  ASSERT_TRUE(SelectWithSpatialReconfiguration(pool_, vfc_, vfc_inferred_, keypoints_, 400, 400,
                                               options_, scratch_, selection_)
                  .ok());
  EXPECT_EQ(selection_.selected, (std::vector<uint32_t>{0, 1, 4, 5}));
}

TEST_F(QsrTest, NotEnoughVfcInferred) {
  // beta 2.0 allows 4 VFC-I, but only m4, m5 are in an under-filled bin: 2 taken, 4 selected.
  options_.inferred_ratio = 2.0;
  ASSERT_TRUE(SelectWithSpatialReconfiguration(pool_, vfc_, vfc_inferred_, keypoints_, 400, 400,
                                               options_, scratch_, selection_)
                  .ok());
  EXPECT_EQ(selection_.selected, (std::vector<uint32_t>{0, 1, 4, 5}));
  EXPECT_EQ(selection_.num_vfc_inferred, 2u);
  // No VFC-I at all: only the VFC quota of bin 0 (2), bin 3 stays empty.
  ASSERT_TRUE(SelectWithSpatialReconfiguration(pool_, vfc_, {}, keypoints_, 400, 400, options_,
                                               scratch_, selection_)
                  .ok());
  // Now N_b: bin 0 = 3 only -> quota 4 for bin 0: all three VFC.
  EXPECT_EQ(selection_.selected, (std::vector<uint32_t>{0, 1, 2}));
  EXPECT_EQ(selection_.bin_quotas[0], 4u);
  EXPECT_EQ(selection_.num_vfc_inferred, 0u);
}

TEST_F(QsrTest, EmptyBinsGetNoQuota) {
  // All in one bin and N = 2: quota 2 there, 0 elsewhere; the best two VFC.
  options_.qsr_budget = 2;
  ASSERT_TRUE(SelectWithSpatialReconfiguration(pool_, vfc_, {}, keypoints_, 400, 400, options_,
                                               scratch_, selection_)
                  .ok());
  EXPECT_EQ(selection_.selected, (std::vector<uint32_t>{0, 1}));
  EXPECT_EQ(std::accumulate(selection_.bin_quotas.begin(), selection_.bin_quotas.end(), 0u), 2u);
  EXPECT_EQ(selection_.bin_quotas[0], 2u);
}

TEST_F(QsrTest, WithoutQsrTakesTheSameCountsByScore) {
  // QSR (beta 0.5) selects 2 VFC + 1 VFC-I. Without QSR: the 2 best VFC by E (m0, m1) and the
  // best VFC-I by E' (m3, 0.95, in the dense bin 0 that QSR refused).
  options_.inferred_ratio = 0.5;
  ASSERT_TRUE(SelectWithoutSpatialReconfiguration(pool_, vfc_, vfc_inferred_, keypoints_, 400,
                                                  400, options_, scratch_, selection_)
                  .ok());
  EXPECT_EQ(selection_.selected, (std::vector<uint32_t>{0, 1, 3}));
  EXPECT_EQ(selection_.num_vfc, 2u);
  EXPECT_EQ(selection_.num_vfc_inferred, 1u);
  EXPECT_EQ(selection_.bin_selected[0], 3u);
}

TEST_F(QsrTest, BinsOfEdgeAndNonFiniteKeypoints) {
  // x = width exactly -> last column; negative and NaN -> column / row 0.
  keypoints_[0] = 400;
  keypoints_[1] = 400;  // m0 -> bin 15
  keypoints_[2] = -5;
  keypoints_[3] = std::numeric_limits<float>::quiet_NaN();  // m1 -> bin 0
  ASSERT_TRUE(SelectWithSpatialReconfiguration(pool_, std::vector<uint32_t>{0, 1}, {}, keypoints_,
                                               400, 400, options_, scratch_, selection_)
                  .ok());
  EXPECT_EQ(selection_.bin_matches[15], 1u);
  EXPECT_EQ(selection_.bin_matches[0], 1u);
  // 2 x 1 bins: x 350 of 400 -> column 1.
  options_.qsr_bins_x = 2;
  options_.qsr_bins_y = 1;
  ASSERT_TRUE(SelectWithSpatialReconfiguration(pool_, std::vector<uint32_t>{4}, {}, keypoints_,
                                               400, 400, options_, scratch_, selection_)
                  .ok());
  EXPECT_EQ(selection_.bin_matches, (std::vector<uint32_t>{0, 1}));
}

TEST_F(QsrTest, RejectsBadInput) {
  Status s = SelectWithSpatialReconfiguration(pool_, vfc_, {}, keypoints_, 0, 400, options_,
                                              scratch_, selection_);
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  std::vector<float> short_keypoints(keypoints_.begin(), keypoints_.begin() + 2);
  s = SelectWithSpatialReconfiguration(pool_, vfc_, {}, short_keypoints, 400, 400, options_,
                                       scratch_, selection_);
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find("query descriptor 1"), std::string::npos) << s.message();
  s = SelectWithSpatialReconfiguration(pool_, std::vector<uint32_t>{99}, {}, keypoints_, 400, 400,
                                       options_, scratch_, selection_);
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace cpfloc
