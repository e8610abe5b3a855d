// Beyond the paper (issue 15): a pose prior loosens step 2 inside its region. The prior keeps a
// fraction of the map's images, hence of the points a query descriptor can be confused with, so
// inside that region a wider Hamming threshold costs no more false candidates than the whole map
// costs at tau. The threshold grows per query while the region's matches stay within the whole
// map's match count at tau (the global search's own candidate budget), at most by a slack.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "matching/match.h"
#include "model/views.h"

namespace cpfloc {

struct PriorRegionMatchingScratch {
  std::vector<uint8_t> in_region;      // per match: its point is seen by an allowed image
  std::vector<uint32_t> region_count;  // per Hamming distance: region matches
};

// `matches` found at a threshold of at least tau + max_slack. Keeps every match with h <= tau
// and, of those with tau < h <= tau', the ones whose point an allowed image sees, where tau' is
// the largest threshold in [tau, tau + max_slack] at which the region holds at most as many
// matches as the whole map holds at tau. Returns tau'. `allowed_images`: one flag per image.
uint32_t KeepPriorRegionMatches(const VisibilityView& visibility, std::span<const uint8_t> allowed_images,
                                uint32_t tau, uint32_t max_slack, PriorRegionMatchingScratch& scratch,
                                std::vector<Match>& matches);

}  // namespace cpfloc
