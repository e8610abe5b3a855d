#include "filtering/filter_cascade.h"

#include <gtest/gtest.h>

#include <cmath>

#include "matching/view_fixtures.h"

namespace cpfloc {
namespace {

using testing::InvertedFileFixture;
using testing::LowBits;
using testing::VisibilityFixture;

// Four words; word i holds p_i (signature 0) and p_{i+4} (18 low bits). Query q_i is in word i
// with signature 0, at keypoint (100 i + 10, 10) of a 400 x 400 image.
// Image 0 sees p0..p7 (|P^0| = 8), image 1 sees p4..p7, image 2 sees p7.
class FilterCascadeTest : public ::testing::Test {
 protected:
  FilterCascadeTest()
      : ivf_({{{0, {0}}, {4, {LowBits(18)}}},
              {{1, {0}}, {5, {LowBits(18)}}},
              {{2, {0}}, {6, {LowBits(18)}}},
              {{3, {0}}, {7, {LowBits(18)}}}},
             1),
        vis_({{0}, {0}, {0}, {0}, {0, 1}, {0, 1}, {0, 1}, {0, 1, 2}}, 3) {
    for (uint32_t i = 0; i < 4; ++i) {
      words_.push_back(i);
      signatures_.push_back(0);
      keypoints_.push_back(100.0f * i + 10);
      keypoints_.push_back(10);
    }
  }
  CascadeQuery Query() const {
    CascadeQuery query;
    query.words = words_;
    query.signatures = signatures_;
    query.keypoints_xy = keypoints_;
    query.image_width = query.image_height = 400;
    return query;
  }

  InvertedFileFixture ivf_;
  VisibilityFixture vis_;
  std::vector<uint32_t> words_;
  std::vector<uint64_t> signatures_;
  std::vector<float> keypoints_;
  CascadeScratch scratch_;
  CascadeResult result_;
};

TEST_F(FilterCascadeTest, RunsEveryStage) {
  // Per q_i: P(q_i) = {p_i: h 0, p_{i+4}: h 18}: sum h~ = 1 + 19 = 20, |P| = 2;
  //   t'(q_i, p_i) = 20 / 2 = 10, t'(q_i, p_{i+4}) = 20 / 38 = 0.526316; every |Q(p)| = 1 -> t = 1.
  //   E(p_i) = 10 w(0) = 31.152;
  //   E(p_{i+4}) = 0.526316 (16/18)^2 exp(-(18/16)^2) = 0.526316 * 0.222865 = 0.117297.
  // FC = the four p_i, all seen by image 0 only -> image 0: 4 votes, S = 4 * 31.152 / sqrt(8).
  // VC = all 8 (image 0 sees every point). VFC = 4, VNFC = 4, w_VFC^0 = w_VNFC^0 = 4:
  //   E'(p_{i+4}) = 0.117297 + 0.4 ln 2 = 0.394556 < 0.8 -> no VFC-I. QSR takes the 4 VFC.
  CascadeOptions options;
  options.min_feature_confident = 0;  // the paper's fixed alpha, as computed above
  ASSERT_TRUE(RunFilterCascade(ivf_.view, vis_.view, Query(), options, scratch_, result_).ok());
  const CascadeDiagnostics& d = result_.diagnostics;
  EXPECT_EQ(d.effective_confidence_threshold, 0.8);
  EXPECT_EQ(d.num_query_descriptors, 4u);
  EXPECT_EQ(d.num_matches, 8u);
  EXPECT_EQ(d.num_ratio_test_passed, 8u);
  EXPECT_EQ(d.num_pool, 8u);
  EXPECT_EQ(d.num_feature_confident, 4u);
  EXPECT_EQ(d.num_images_voted, 1u);
  EXPECT_EQ(d.num_images_ranked, 1u);
  ASSERT_EQ(d.top_k_images.size(), 1u);
  EXPECT_EQ(d.top_k_images[0].image_id, 0u);
  EXPECT_NEAR(d.top_k_images[0].score, 4 * 10 * 4 * std::exp(-0.25) / std::sqrt(8.0), 1e-9);
  EXPECT_EQ(d.num_visibility_confident, 8u);
  EXPECT_EQ(d.num_visibility_pool, 8u);
  EXPECT_EQ(d.num_vfc, 4u);
  EXPECT_EQ(d.num_vnfc, 4u);
  EXPECT_EQ(d.num_vfc_inferred, 0u);
  EXPECT_EQ(d.num_selected, 4u);
  EXPECT_EQ(d.num_selected_vfc, 4u);
  ASSERT_EQ(result_.selection.size(), 4u);
  for (uint32_t index : result_.selection) {
    EXPECT_EQ(result_.matches[index].hamming_distance, 0u);
    EXPECT_EQ(result_.matches[index].point_id, result_.matches[index].query_index);
  }
  const Match& weak = result_.matches[1];  // (q0, p4)
  EXPECT_EQ(weak.point_id, 4u);
  EXPECT_NEAR(weak.score, 0.117297, 1e-6);
  EXPECT_NEAR(weak.updated_score, 0.394556, 1e-6);
  EXPECT_EQ(result_.visibility_pool.size(), 8u);
}

TEST_F(FilterCascadeTest, TooFewConfidentMatchesLowerAlphaForVotingAndSelection) {
  // The fixture of RunsEveryStage: only the four p_i reach alpha = 0.8. With at least 6
  // confident matches asked for, alpha comes down to the 6th best E, 0.117297 (the p_{i+4}), so
  // all 8 vote: image 0 gets 4 votes, image 1 (p4..p7) 4, image 2 (p7) 1 (< min_votes 3).
  // Every VC match is then VFC and QSR takes all 8.
  CascadeOptions options;
  options.min_feature_confident = 6;
  ASSERT_TRUE(RunFilterCascade(ivf_.view, vis_.view, Query(), options, scratch_, result_).ok());
  const CascadeDiagnostics& d = result_.diagnostics;
  EXPECT_NEAR(d.effective_confidence_threshold, 0.117297, 1e-6);
  EXPECT_EQ(d.num_feature_confident, 8u);
  EXPECT_EQ(d.num_images_voted, 3u);
  EXPECT_EQ(d.num_images_ranked, 2u);
  EXPECT_EQ(d.num_visibility_confident, 8u);
  EXPECT_EQ(d.num_vfc, 8u);
  EXPECT_EQ(d.num_vnfc, 0u);
  EXPECT_EQ(d.num_selected, 8u);
  // Asking for no more than alpha already keeps: the paper's run, unchanged.
  options.min_feature_confident = 4;
  ASSERT_TRUE(RunFilterCascade(ivf_.view, vis_.view, Query(), options, scratch_, result_).ok());
  EXPECT_EQ(result_.diagnostics.effective_confidence_threshold, 0.8);
  EXPECT_EQ(result_.diagnostics.num_feature_confident, 4u);
  EXPECT_EQ(result_.diagnostics.num_selected, 4u);
}

TEST_F(FilterCascadeTest, BaselineVotingSendsEveryVcMatch) {
  // E = w(h): w(0) = 3.115 (FC), w(18) = 0.222865 (not FC). Same single image; every VC match
  // is taken as VFC, so QSR gets all 8.
  // With tau = 19 for the baseline too (baseline_hamming_threshold = 19).
  CascadeOptions options;
  options.baseline_voting = true;
  options.baseline_hamming_threshold = 19;
  options.min_feature_confident = 0;
  ASSERT_TRUE(RunFilterCascade(ivf_.view, vis_.view, Query(), options, scratch_, result_).ok());
  EXPECT_EQ(result_.diagnostics.num_feature_confident, 4u);
  EXPECT_EQ(result_.diagnostics.num_vfc, 8u);
  EXPECT_EQ(result_.diagnostics.num_selected, 8u);
  EXPECT_NEAR(result_.matches[1].score, std::pow(16.0 / 18, 2) * std::exp(-std::pow(18.0 / 16, 2)),
              1e-12);
}

TEST_F(FilterCascadeTest, BaselineVotingUsesThePapersBestThreshold11) {
  // The default baseline tau is 11 (paper Sec. 4.4): the h = 18 matches are not matched at all,
  // whatever hamming_threshold says; the 4 exact ones remain.
  CascadeOptions options;
  options.baseline_voting = true;
  ASSERT_EQ(options.baseline_hamming_threshold, 11u);
  ASSERT_EQ(options.effective_hamming_threshold(), 11u);
  ASSERT_TRUE(RunFilterCascade(ivf_.view, vis_.view, Query(), options, scratch_, result_).ok());
  EXPECT_EQ(result_.diagnostics.num_matches, 4u);
  EXPECT_EQ(result_.diagnostics.num_vfc, 4u);
  for (const Match& m : result_.matches) EXPECT_LE(m.hamming_distance, 11u);
  // Without baseline voting the cascade's tau (19) applies.
  options.baseline_voting = false;
  ASSERT_TRUE(RunFilterCascade(ivf_.view, vis_.view, Query(), options, scratch_, result_).ok());
  EXPECT_EQ(result_.diagnostics.num_matches, 8u);
}

TEST_F(FilterCascadeTest, RejectsInconsistentOptions) {
  CascadeOptions options = CascadeOptions::Sf0();  // 128 bits against a 64-bit model
  Status s = RunFilterCascade(ivf_.view, vis_.view, Query(), options, scratch_, result_);
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find("signature_bits = 128"), std::string::npos) << s.message();
  options = CascadeOptions();
  options.top_k = 0;
  s = RunFilterCascade(ivf_.view, vis_.view, Query(), options, scratch_, result_);
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find("top_k"), std::string::npos);
}

}  // namespace
}  // namespace cpfloc
