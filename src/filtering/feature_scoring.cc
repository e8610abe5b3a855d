#include "filtering/feature_scoring.h"

namespace cpfloc {
namespace {

template <bool kUseBilateral>
FeatureScoringCounts ScoreAndCompact(const GaussianWeight& weight, double confidence_threshold,
                                     std::vector<Match>& matches) {
  FeatureScoringCounts counts;
  counts.num_matches = matches.size();
  size_t kept = 0;
  for (size_t i = 0; i < matches.size(); ++i) {
    Match m = matches[i];
    const double w = weight(m.hamming_distance);
    m.score = kUseBilateral ? m.bilateral_score * w : w;
    m.updated_score = m.score;
    if (!(m.score > 0)) continue;
    counts.num_feature_confident += IsFeatureConfident(m, confidence_threshold) ? 1 : 0;
    matches[kept++] = m;
  }
  matches.resize(kept);
  counts.num_pool = kept;
  return counts;
}

}  // namespace

FeatureScoringCounts ScoreMatchesAndKeepPool(const GaussianWeight& weight,
                                             double confidence_threshold,
                                             std::vector<Match>& matches) {
  return ScoreAndCompact<true>(weight, confidence_threshold, matches);
}

FeatureScoringCounts ScoreMatchesBaselineAndKeepPool(const GaussianWeight& weight,
                                                     double confidence_threshold,
                                                     std::vector<Match>& matches) {
  return ScoreAndCompact<false>(weight, confidence_threshold, matches);
}

}  // namespace cpfloc
