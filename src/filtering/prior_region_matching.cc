#include "filtering/prior_region_matching.h"

#include <algorithm>

namespace cpfloc {

void MarkRegionPoints(const ImagePointIndex& index, std::span<const uint8_t> allowed_images,
                      uint32_t num_points, std::vector<uint64_t>& region_points) {
  region_points.assign((static_cast<size_t>(num_points) + 63) / 64, 0);
  const uint32_t num_images = std::min<uint32_t>(index.num_images(), static_cast<uint32_t>(allowed_images.size()));
  for (uint32_t image = 0; image < num_images; ++image) {
    if (allowed_images[image] == 0) continue;
    index.ForEachPoint(image, [&](uint32_t point) { region_points[point >> 6] |= uint64_t{1} << (point & 63); });
  }
}

void MarkRegionPoints(const VisibilityView& visibility, std::span<const uint8_t> allowed_images,
                      std::vector<uint64_t>& region_points) {
  region_points.assign((static_cast<size_t>(visibility.num_points) + 63) / 64, 0);
  for (uint32_t point = 0; point < visibility.num_points; ++point) {
    bool seen = false;
    visibility.ForEachImage(point, [&](uint32_t image) {
      seen = seen || (image < allowed_images.size() && allowed_images[image] != 0);
    });
    if (seen) region_points[point >> 6] |= uint64_t{1} << (point & 63);
  }
}

uint32_t KeepPriorRegionMatches(std::span<const uint64_t> region_points, uint32_t tau,
                                uint32_t max_slack, PriorRegionMatchingScratch& scratch,
                                std::vector<Match>& matches, std::optional<size_t> map_budget) {
  const uint32_t max_tau = tau + max_slack;
  scratch.region_count.assign(max_tau + 1, 0);
  size_t budget = 0;  // the whole map's matches at tau
  for (const Match& m : matches) {
    if (m.hamming_distance <= tau) ++budget;
    if (m.hamming_distance <= max_tau && IsRegionPoint(region_points, m.point_id)) {
      ++scratch.region_count[m.hamming_distance];
    }
  }
  if (map_budget) budget = *map_budget;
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
    if (h <= tau || (h <= used_tau && IsRegionPoint(region_points, matches[i].point_id))) {
      matches[kept++] = matches[i];
    }
  }
  matches.resize(kept);
  return used_tau;
}

}  // namespace cpfloc
