#include "pipeline/principal_focal_length.h"

#include <algorithm>
#include <vector>

namespace cpfloc {

const PoseHypothesis* PrincipalFocalHypothesis(std::span<const PoseHypothesis> hypotheses,
                                               double ratio, size_t max_hypotheses,
                                               EvenMedian even) {
  if (hypotheses.empty()) return nullptr;
  size_t best = 0;
  for (const auto& h : hypotheses) best = std::max(best, h.num_inliers);
  std::vector<const PoseHypothesis*> candidates;
  for (const auto& h : hypotheses) {
    if (static_cast<double>(h.num_inliers) > ratio * static_cast<double>(best)) candidates.push_back(&h);
  }
  // None qualifies when every count is 0, or with ratio >= 1 (nothing is more than epsilon).
  if (candidates.empty() || max_hypotheses == 0) return nullptr;
  if (candidates.size() > max_hypotheses) {
    std::stable_sort(candidates.begin(), candidates.end(),
                     [](const PoseHypothesis* a, const PoseHypothesis* b) {
                       return a->num_inliers > b->num_inliers;
                     });
    candidates.resize(max_hypotheses);
  }
  std::stable_sort(candidates.begin(), candidates.end(),
                   [](const PoseHypothesis* a, const PoseHypothesis* b) { return a->focal < b->focal; });
  // The aux pose must be one of the hypotheses (odd count: upper == lower).
  const size_t upper = candidates.size() / 2, lower = (candidates.size() - 1) / 2;
  if (even == EvenMedian::kLower) return candidates[lower];
  return candidates[upper]->num_inliers > candidates[lower]->num_inliers ? candidates[upper]
                                                                         : candidates[lower];
}

}  // namespace cpfloc
