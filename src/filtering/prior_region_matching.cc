#include "filtering/prior_region_matching.h"

#include <algorithm>

namespace cpfloc {

uint32_t KeepPriorRegionMatches(const VisibilityView& visibility, std::span<const uint8_t> allowed_images,
                                uint32_t tau, uint32_t max_slack, PriorRegionMatchingScratch& scratch,
                                std::vector<Match>& matches) {
  const uint32_t max_tau = tau + max_slack;
  scratch.in_region.assign(matches.size(), 0);
  scratch.region_count.assign(max_tau + 1, 0);
  size_t budget = 0;  // the whole map's matches at tau
  for (size_t i = 0; i < matches.size(); ++i) {
    const Match& m = matches[i];
    if (m.hamming_distance <= tau) ++budget;
    if (m.hamming_distance > max_tau) continue;
    bool seen = false;
    visibility.ForEachImage(m.point_id, [&](uint32_t image) { seen = seen || allowed_images[image] != 0; });
    scratch.in_region[i] = seen;
    if (seen) ++scratch.region_count[m.hamming_distance];
  }
  // The region's matches at tau never exceed the map's; widen while they stay within it.
  size_t region = 0;
  for (uint32_t h = 0; h <= tau; ++h) region += scratch.region_count[h];
  uint32_t used_tau = tau;
  while (used_tau < max_tau && region + scratch.region_count[used_tau + 1] <= budget) {
    region += scratch.region_count[++used_tau];
  }
  size_t kept = 0;
  for (size_t i = 0; i < matches.size(); ++i) {
    const uint32_t h = matches[i].hamming_distance;
    if (h <= tau || (h <= used_tau && scratch.in_region[i])) matches[kept++] = matches[i];
  }
  matches.resize(kept);
  return used_tau;
}

}  // namespace cpfloc
