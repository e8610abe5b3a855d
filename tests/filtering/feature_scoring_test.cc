#include "filtering/feature_scoring.h"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "filtering/gaussian_weight.h"

namespace cpfloc {
namespace {

TEST(GaussianWeight, HandComputedValuesAtSigma16) {
  // sigma = 64 / 4 = 16, tau = 19.
  const GaussianWeight w(16.0, 19);
  const double plateau = 4.0 * std::exp(-0.25);  // 3.11520...
  EXPECT_DOUBLE_EQ(w(0), plateau);                 // h = 0: exact match, plateau (our reading)
  EXPECT_DOUBLE_EQ(w(1), plateau);
  EXPECT_DOUBLE_EQ(w(8), plateau);                 // h = 0.5 sigma: still the plateau
  EXPECT_NEAR(w(8), 3.115203, 1e-6);
  // h = 9: (16/9)^2 exp(-(9/16)^2) = 3.160494 * exp(-0.316406) = 3.160494 * 0.728764 = 2.303252
  EXPECT_NEAR(w(9), 2.303252, 1e-5);
  // h = 16: 1 * exp(-1) = 0.367879
  EXPECT_NEAR(w(16), 0.367879, 1e-6);
  // h = 19: (16/19)^2 exp(-(19/16)^2) = 0.709141 * exp(-1.410156) = 0.709141 * 0.244106 = 0.173105
  EXPECT_NEAR(w(19), 0.173105, 1e-5);
  EXPECT_EQ(w(20), 0.0);  // above tau
  EXPECT_EQ(w(200), 0.0);
  // Continuous at 0.5 sigma: the first case at h = 8 equals the plateau.
  EXPECT_NEAR(std::pow(16.0 / 8.0, 2) * std::exp(-std::pow(8.0 / 16.0, 2)), plateau, 1e-12);
}

TEST(GaussianWeight, Sigma32For128Bits) {
  const GaussianWeight w(32.0, 32);
  EXPECT_DOUBLE_EQ(w(16), 4.0 * std::exp(-0.25));
  EXPECT_NEAR(w(32), std::exp(-1.0), 1e-12);  // h = sigma
  EXPECT_EQ(w(33), 0.0);
}

Match WithT(uint32_t q, uint32_t h, double bilateral) {
  Match m;
  m.query_index = q;
  m.point_id = q + 100;
  m.hamming_distance = h;
  m.bilateral_score = bilateral;
  return m;
}

TEST(ScoreMatchesAndKeepPool, MultipliesAndDropsZeroScores) {
  // sigma 16, tau 19, alpha 0.8.
  //  m0: T 2.0, h 0   -> E = 2 * 3.115203 = 6.230406  (FC)
  //  m1: T 0.0, h 3   -> E = 0: dropped (rejected by the ratio test)
  //  m2: T 1.0, h 16  -> E = 0.367879 (pool, not FC)
  //  m3: T 2.5, h 16  -> E = 0.919699 (FC)
  //  m4: T 0.3, h 9   -> E = 0.3 * 2.303252 = 0.690976 (pool, not FC)
  const GaussianWeight w(16.0, 19);
  std::vector<Match> matches = {WithT(0, 0, 2.0), WithT(1, 3, 0.0), WithT(2, 16, 1.0),
                                WithT(3, 16, 2.5), WithT(4, 9, 0.3)};
  const FeatureScoringCounts counts = ScoreMatchesAndKeepPool(w, 0.8, matches);
  EXPECT_EQ(counts.num_matches, 5u);
  EXPECT_EQ(counts.num_pool, 4u);
  EXPECT_EQ(counts.num_feature_confident, 2u);
  ASSERT_EQ(matches.size(), 4u);
  EXPECT_EQ(matches[0].query_index, 0u);
  EXPECT_EQ(matches[1].query_index, 2u);
  EXPECT_EQ(matches[2].query_index, 3u);
  EXPECT_EQ(matches[3].query_index, 4u);
  EXPECT_NEAR(matches[0].score, 6.230406, 1e-5);
  EXPECT_NEAR(matches[1].score, 0.367879, 1e-6);
  EXPECT_NEAR(matches[2].score, 0.919699, 1e-5);
  EXPECT_NEAR(matches[3].score, 0.690976, 1e-5);
  for (const Match& m : matches) EXPECT_EQ(m.updated_score, m.score);
}

TEST(ScoreMatchesBaselineAndKeepPool, UsesTheWeightAlone) {
  // Baseline: E = w(h) whatever T; tau 11: w(11) = (16/11)^2 exp(-(11/16)^2)
  //   = 2.115702 * exp(-0.472656) = 2.115702 * 0.623344 = 1.318809 (FC at alpha 0.8).
  const GaussianWeight w(16.0, 11);
  std::vector<Match> matches = {WithT(0, 11, 0.0), WithT(1, 12, 5.0), WithT(2, 2, 0.0)};
  const FeatureScoringCounts counts = ScoreMatchesBaselineAndKeepPool(w, 0.8, matches);
  EXPECT_EQ(counts.num_pool, 2u);
  EXPECT_EQ(counts.num_feature_confident, 2u);
  ASSERT_EQ(matches.size(), 2u);
  EXPECT_NEAR(matches[0].score, 1.318809, 1e-5);
  EXPECT_DOUBLE_EQ(matches[1].score, 4.0 * std::exp(-0.25));
}

std::vector<Match> WithScores(const std::vector<double>& scores) {
  std::vector<Match> pool;
  for (size_t i = 0; i < scores.size(); ++i) {
    Match m;
    m.query_index = static_cast<uint32_t>(i);
    m.score = m.updated_score = scores[i];
    pool.push_back(m);
  }
  return pool;
}

TEST(AdaptConfidenceThreshold, KeepsAlphaWhenEnoughMatchesReachIt) {
  std::vector<double> scratch;
  const auto pool = WithScores({0.9, 0.85, 0.8, 0.2, 0.1});
  EXPECT_EQ(AdaptConfidenceThreshold(pool, 0.8, 3, scratch), 0.8);  // exactly 3 reach 0.8
  EXPECT_EQ(AdaptConfidenceThreshold(pool, 0.8, 2, scratch), 0.8);
  EXPECT_EQ(AdaptConfidenceThreshold(pool, 0.8, 0, scratch), 0.8);  // 0: the paper's fixed alpha
  EXPECT_EQ(AdaptConfidenceThreshold({}, 0.8, 100, scratch), 0.8);
}

TEST(AdaptConfidenceThreshold, ComesDownToTheNthBestScore) {
  std::vector<double> scratch;
  // Two reach alpha; the 4th best score is 0.3, so that the 4 best are confident.
  const auto pool = WithScores({0.1, 0.95, 0.3, 0.05, 0.9, 0.4, 0.2});
  const double alpha = AdaptConfidenceThreshold(pool, 0.8, 4, scratch);
  EXPECT_EQ(alpha, 0.3);
  size_t confident = 0;
  for (const Match& m : pool) confident += IsFeatureConfident(m, alpha) ? 1 : 0;
  EXPECT_EQ(confident, 4u);
  // A pool smaller than the minimum: every match becomes confident (its lowest score).
  EXPECT_EQ(AdaptConfidenceThreshold(pool, 0.8, 100, scratch), 0.05);
  // Ties at the cut keep every tied match (>= alpha).
  const auto tied = WithScores({0.5, 0.5, 0.5, 0.1});
  EXPECT_EQ(AdaptConfidenceThreshold(tied, 0.8, 2, scratch), 0.5);
}

}  // namespace
}  // namespace cpfloc
