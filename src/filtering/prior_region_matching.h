// Beyond the paper (issue 15): a pose prior loosens step 2 inside its region. The prior keeps a
// fraction of the map's images, hence of the points a query descriptor can be confused with, so
// inside that region a wider Hamming threshold costs no more false candidates than the whole map
// costs at tau. The threshold grows per query while the region's matches stay within the whole
// map's match count at tau (the global search's own candidate budget), at most by a slack.
//
// The region is a bitset over the model's points (one bit per point: bit p % 64 of word p / 64,
// the layout of MatchingOptions::region_points), so the matcher drops a hit beyond tau outside
// the region as it finds it, and the scan at tau + slack costs little more than the scan at tau.
#pragma once

#include <cstdint>
#include <optional>
#include <span>
#include <vector>

#include "matching/match.h"
#include "model/image_point_index.h"
#include "model/views.h"

namespace cpfloc {

inline bool IsRegionPoint(std::span<const uint64_t> region_points, uint32_t point) {
  const size_t word = point >> 6;
  return word < region_points.size() && ((region_points[word] >> (point & 63)) & 1) != 0;
}

// `region_points` (resized to num_points bits, cleared first): the points an allowed image sees
// (`allowed_images`: one flag per image of `index`). Costs the allowed images' observations.
void MarkRegionPoints(const ImagePointIndex& index, std::span<const uint8_t> allowed_images,
                      uint32_t num_points, std::vector<uint64_t>& region_points);
// The same from the point -> image direction, for a model opened without the image -> point
// index: one pass over the whole visibility graph.
void MarkRegionPoints(const VisibilityView& visibility, std::span<const uint8_t> allowed_images,
                      std::vector<uint64_t>& region_points);

struct PriorRegionMatchingScratch {
  std::vector<uint32_t> region_count;  // per Hamming distance: region matches
};

// `matches` found at a threshold of at least tau + max_slack (those beyond tau may already be
// limited to region points). Keeps every match with h <= tau and, of those with tau < h <= tau',
// the ones of region points, where tau' is the largest threshold in [tau, tau + max_slack] at
// which the region holds at most as many matches as the whole map holds at tau: `map_budget`
// when given (matches limited to the region at every distance no longer show the map's count),
// else counted from `matches`. Returns tau'.
uint32_t KeepPriorRegionMatches(std::span<const uint64_t> region_points, uint32_t tau,
                                uint32_t max_slack, PriorRegionMatchingScratch& scratch,
                                std::vector<Match>& matches,
                                std::optional<size_t> map_budget = std::nullopt);

}  // namespace cpfloc
