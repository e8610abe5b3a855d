#include "matching/hamming_ratio_test.h"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "matching/view_fixtures.h"

namespace cpfloc {
namespace {

constexpr auto M = testing::MatchAt;

TEST(BilateralHammingRatioTest, HandComputedWithExactMatchesAndShiftedDistances) {
  // Shifted distances h~ = h + 1.
  // Q(p0) = {q0: h 0, q1: h 4} -> sum h~ = 1 + 5 = 6, |Q| = 2:
  //   t(q0,p0) = 6 / (1 * 4) = 1.5;  t(q1,p0) = 6 / (5 * 4) = 0.3 (= phi: kept, test is >=).
  // Q(p1) = {q0: h 9} -> t(q0,p1) = 10 / (10 * 1) = 1.
  // Q(p2) = {q2: h 7} -> t = 8 / 8 = 1.
  // P(q0) = {p0: h 0, p1: h 9} -> sum h~ = 1 + 10 = 11, |P| = 2:
  //   t'(q0,p0) = 11 / (1 * 2) = 5.5;  t'(q0,p1) = 11 / (10 * 2) = 0.55.
  // P(q1) = {p0: h 4} -> t' = 5 / 5 = 1.  P(q2) = {p2: h 7} -> t' = 1.
  std::vector<Match> matches = {M(0, 0, 0), M(0, 1, 9), M(1, 0, 4), M(2, 2, 7)};
  RatioTestScratch scratch;
  EXPECT_EQ(ApplyBilateralHammingRatioTest(matches, 0.3, RatioTestForm::kOffsetAllDistances, scratch), 4u);
  EXPECT_DOUBLE_EQ(matches[0].image_ratio, 1.5);
  EXPECT_DOUBLE_EQ(matches[0].model_ratio, 5.5);
  EXPECT_DOUBLE_EQ(matches[0].bilateral_score, 5.5);
  EXPECT_DOUBLE_EQ(matches[1].image_ratio, 1.0);
  EXPECT_DOUBLE_EQ(matches[1].model_ratio, 0.55);
  EXPECT_DOUBLE_EQ(matches[1].bilateral_score, 0.55);
  EXPECT_DOUBLE_EQ(matches[2].image_ratio, 0.3);
  EXPECT_DOUBLE_EQ(matches[2].model_ratio, 1.0);
  EXPECT_DOUBLE_EQ(matches[2].bilateral_score, 1.0);
  EXPECT_DOUBLE_EQ(matches[3].image_ratio, 1.0);
  EXPECT_DOUBLE_EQ(matches[3].bilateral_score, 1.0);
}

TEST(BilateralHammingRatioTest, RejectsAmbiguousMatchOnTheImageSide) {
  // Q(p5) = {q4: h 2, q5: h 10, q6: h 10} -> sum h~ = 3 + 11 + 11 = 25, |Q|^2 = 9:
  //   t(q4) = 25 / (3 * 9) = 0.9259 (kept), t(q5) = t(q6) = 25 / (11 * 9) = 0.2525 < 0.3.
  // Each q has one point, so t' = 1; the rejected ones get T = 0 but keep t and t'.
  std::vector<Match> matches = {M(4, 5, 2), M(5, 5, 10), M(6, 5, 10)};
  RatioTestScratch scratch;
  EXPECT_EQ(ApplyBilateralHammingRatioTest(matches, 0.3, RatioTestForm::kOffsetAllDistances, scratch), 1u);
  EXPECT_NEAR(matches[0].image_ratio, 25.0 / 27.0, 1e-12);
  EXPECT_DOUBLE_EQ(matches[0].bilateral_score, 1.0);
  EXPECT_NEAR(matches[1].image_ratio, 25.0 / 99.0, 1e-12);
  EXPECT_DOUBLE_EQ(matches[1].model_ratio, 1.0);
  EXPECT_DOUBLE_EQ(matches[1].bilateral_score, 0.0);
  EXPECT_DOUBLE_EQ(matches[2].bilateral_score, 0.0);
}

TEST(BilateralHammingRatioTest, UniqueExactMatchIsFiniteAndKept) {
  // |Q(p)| = |P(q)| = 1 with h = 0: the paper's 0 / 0 becomes 1 / 1 = 1.
  std::vector<Match> matches = {M(7, 9, 0)};
  RatioTestScratch scratch;
  EXPECT_EQ(ApplyBilateralHammingRatioTest(matches, 0.3, RatioTestForm::kOffsetAllDistances, scratch), 1u);
  EXPECT_DOUBLE_EQ(matches[0].image_ratio, 1.0);
  EXPECT_DOUBLE_EQ(matches[0].model_ratio, 1.0);
  EXPECT_DOUBLE_EQ(matches[0].bilateral_score, 1.0);
}

TEST(BilateralHammingRatioTest, EqualDistancesGiveThePapersRatios) {
  // Two descriptors at the same distance 6 to p0: t = 2*7 / (7 * 4) = 0.5 as the paper's
  // 2*6 / (6 * 4). A query with two points at distance 6: t' = 14 / (7 * 2) = 1.
  std::vector<Match> matches = {M(0, 0, 6), M(1, 0, 6), M(2, 3, 6), M(2, 4, 6)};
  RatioTestScratch scratch;
  ApplyBilateralHammingRatioTest(matches, 0.3, RatioTestForm::kOffsetAllDistances, scratch);
  EXPECT_DOUBLE_EQ(matches[0].image_ratio, 0.5);
  EXPECT_DOUBLE_EQ(matches[1].image_ratio, 0.5);
  EXPECT_DOUBLE_EQ(matches[2].model_ratio, 1.0);
  EXPECT_DOUBLE_EQ(matches[3].model_ratio, 1.0);
}

TEST(BilateralHammingRatioTest, ManyPointsReuseTheScratch) {
  // 3000 points, each matched by two descriptors at distances 1 and 3 (h~ 2 and 4, sum 6):
  // t = 6 / (2 * 4) = 0.75 and 6 / (4 * 4) = 0.375; the scratch is reused across calls.
  std::vector<Match> matches;
  for (uint32_t p = 0; p < 3000; ++p) {
    matches.push_back(M(2 * p, p * 977u, 1));
    matches.push_back(M(2 * p + 1, p * 977u, 3));
  }
  RatioTestScratch scratch;
  for (int round = 0; round < 2; ++round) {
    EXPECT_EQ(ApplyBilateralHammingRatioTest(matches, 0.3, RatioTestForm::kOffsetAllDistances, scratch), matches.size());
    for (size_t i = 0; i < matches.size(); ++i) {
      EXPECT_DOUBLE_EQ(matches[i].image_ratio, i % 2 == 0 ? 0.75 : 0.375);
    }
  }
  std::vector<Match> none;
  EXPECT_EQ(ApplyBilateralHammingRatioTest(none, 0.3, RatioTestForm::kOffsetAllDistances, scratch), 0u);
}


// The `paper` form (kPaperWithAuthorsGuards): the paper's ratios; the image side multiplied out
// (phi h |Q|^2 <= sum h), the model side mean h / (h + 1).
TEST(BilateralHammingRatioTest, PaperFormHandComputed) {
  // The matches of the first test. Q(p0) = {q0: 0, q1: 4}: sum 4, |Q| = 2.
  //   q0: h = 0, passes (0 <= 4), t = inf.  q1: t = 4 / (4 * 4) = 0.25 < 0.3: rejected
  //   (0.3 * 4 * 4 = 4.8 > 4), where the +1 form keeps it at exactly 0.3.
  // Q(p1) = {q0: 9}: t = 9 / 9 = 1.  Q(p2) = {q2: 7}: t = 1.
  // P(q0) = {p0: 0, p1: 9}: mean 4.5: t'(q0,p0) = 4.5 / 1 = 4.5, t'(q0,p1) = 4.5 / 10 = 0.45.
  // P(q1) = {p0: 4}: t' = 4 / 5 = 0.8.  P(q2) = {p2: 7}: t' = 7 / 8 = 0.875 (the +1 form: 1).
  std::vector<Match> matches = {M(0, 0, 0), M(0, 1, 9), M(1, 0, 4), M(2, 2, 7)};
  RatioTestScratch scratch;
  EXPECT_EQ(ApplyBilateralHammingRatioTest(matches, 0.3, RatioTestForm::kPaperWithAuthorsGuards,
                                           scratch),
            3u);
  EXPECT_TRUE(std::isinf(matches[0].image_ratio));
  EXPECT_DOUBLE_EQ(matches[0].model_ratio, 4.5);
  EXPECT_DOUBLE_EQ(matches[0].bilateral_score, 4.5);
  EXPECT_DOUBLE_EQ(matches[1].image_ratio, 1.0);
  EXPECT_DOUBLE_EQ(matches[1].model_ratio, 0.45);
  EXPECT_DOUBLE_EQ(matches[1].bilateral_score, 0.45);
  EXPECT_DOUBLE_EQ(matches[2].image_ratio, 0.25);
  EXPECT_DOUBLE_EQ(matches[2].model_ratio, 0.8);
  EXPECT_DOUBLE_EQ(matches[2].bilateral_score, 0.0);
  EXPECT_DOUBLE_EQ(matches[3].image_ratio, 1.0);
  EXPECT_DOUBLE_EQ(matches[3].model_ratio, 7.0 / 8.0);
  EXPECT_DOUBLE_EQ(matches[3].bilateral_score, 7.0 / 8.0);
}

TEST(BilateralHammingRatioTest, PaperFormExactMatches) {
  // A unique exact match passes the image side with no offset (0 <= 0) and gets t' = 0 / 1 = 0.
  // Two exact matches of one point: both pass (0 <= 0). An exact match beside a far one in
  // P(q): t' = mean / 1.
  std::vector<Match> matches = {M(7, 9, 0), M(1, 3, 0), M(2, 3, 0), M(4, 5, 0), M(4, 6, 12)};
  RatioTestScratch scratch;
  EXPECT_EQ(ApplyBilateralHammingRatioTest(matches, 0.3, RatioTestForm::kPaperWithAuthorsGuards,
                                           scratch),
            5u);
  EXPECT_DOUBLE_EQ(matches[0].model_ratio, 0.0);
  EXPECT_DOUBLE_EQ(matches[0].bilateral_score, 0.0);
  EXPECT_DOUBLE_EQ(matches[1].model_ratio, 0.0);
  EXPECT_DOUBLE_EQ(matches[3].model_ratio, 6.0);
  EXPECT_DOUBLE_EQ(matches[4].model_ratio, 6.0 / 13.0);
  // The same input in the +1 form: unique matches score t' = 1.
  EXPECT_EQ(ApplyBilateralHammingRatioTest(matches, 0.3, RatioTestForm::kOffsetAllDistances,
                                           scratch),
            5u);
  EXPECT_DOUBLE_EQ(matches[0].model_ratio, 1.0);
}

}  // namespace
}  // namespace cpfloc
