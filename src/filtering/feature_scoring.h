// METHOD.md step 4 / paper Eq. 5: E(m) = T(m) w(h(m)); pool M = {E > 0}, FC = {E >= alpha}.
#pragma once

#include <cstddef>
#include <vector>

#include "filtering/gaussian_weight.h"
#include "matching/match.h"

namespace cpfloc {

struct FeatureScoringCounts {
  size_t num_matches = 0;             // matches scored (step 2 output)
  size_t num_pool = 0;                // |M|
  size_t num_feature_confident = 0;   // |FC|
};

// Sets score = updated_score = bilateral_score * w(h) and removes, in place and keeping order,
// every match with E <= 0: afterwards `matches` is the pool M. `kept_from` (optional): for each
// pool match, its index before the removal.
FeatureScoringCounts ScoreMatchesAndKeepPool(const GaussianWeight& weight,
                                             double confidence_threshold,
                                             std::vector<Match>& matches,
                                             std::vector<uint32_t>* kept_from = nullptr);

// Ablation "baseline voting": score = updated_score = w(h) (paper Eq. 4 only, the bilateral
// ratio test is ignored); keeps E > 0 as above.
FeatureScoringCounts ScoreMatchesBaselineAndKeepPool(const GaussianWeight& weight,
                                                     double confidence_threshold,
                                                     std::vector<Match>& matches);

// Beyond the paper (CascadeOptions::min_feature_confident): the threshold steps 4-7 use. alpha
// when min_confident is 0 or at least min_confident pool matches reach it; otherwise the score of
// the min_confident-th best pool match (every match when the pool is smaller), never above alpha.
// `scores` is scratch.
double AdaptConfidenceThreshold(const std::vector<Match>& pool, double alpha, uint32_t min_confident,
                                std::vector<double>& scores);

inline bool IsFeatureConfident(const Match& m, double confidence_threshold) {
  return m.score >= confidence_threshold;
}

}  // namespace cpfloc
