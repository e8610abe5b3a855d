#include "filtering/feature_scoring.h"

#include <algorithm>
#include <cstddef>
#include <functional>

namespace cpfloc {
namespace {

template <bool kUseBilateral>
FeatureScoringCounts ScoreAndCompact(const GaussianWeight& weight, double confidence_threshold,
                                     std::vector<Match>& matches, std::vector<uint32_t>* kept_from) {
  FeatureScoringCounts counts;
  if (kept_from != nullptr) kept_from->clear();
  counts.num_matches = matches.size();
  size_t kept = 0;
  for (size_t i = 0; i < matches.size(); ++i) {
    Match m = matches[i];
    const double w = weight(m.hamming_distance);
    m.score = kUseBilateral ? m.bilateral_score * w : w;
    m.updated_score = m.score;
    if (!(m.score > 0)) continue;
    counts.num_feature_confident += IsFeatureConfident(m, confidence_threshold) ? 1 : 0;
    if (kept_from != nullptr) kept_from->push_back(static_cast<uint32_t>(i));
    matches[kept++] = m;
  }
  matches.resize(kept);
  counts.num_pool = kept;
  return counts;
}

}  // namespace

double AdaptConfidenceThreshold(const std::vector<Match>& pool, double alpha, uint32_t min_confident,
                                std::vector<double>& scores) {
  if (min_confident == 0 || pool.empty()) return alpha;
  size_t confident = 0;
  for (const Match& m : pool) confident += IsFeatureConfident(m, alpha) ? 1 : 0;
  if (confident >= min_confident) return alpha;
  scores.clear();
  for (const Match& m : pool) scores.push_back(m.score);
  const size_t k = std::min<size_t>(min_confident, scores.size()) - 1;
  std::nth_element(scores.begin(), scores.begin() + static_cast<std::ptrdiff_t>(k), scores.end(),
                   std::greater<double>());
  return std::min(alpha, scores[k]);
}

FeatureScoringCounts ScoreMatchesAndKeepPool(const GaussianWeight& weight,
                                             double confidence_threshold,
                                             std::vector<Match>& matches,
                                             std::vector<uint32_t>* kept_from) {
  return ScoreAndCompact<true>(weight, confidence_threshold, matches, kept_from);
}

FeatureScoringCounts ScoreMatchesBaselineAndKeepPool(const GaussianWeight& weight,
                                                     double confidence_threshold,
                                                     std::vector<Match>& matches) {
  return ScoreAndCompact<false>(weight, confidence_threshold, matches, nullptr);
}

}  // namespace cpfloc
