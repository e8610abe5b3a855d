// METHOD.md step 6: the matches of M whose point is seen by a top-k image (VC, M^{d(k)}) or by a
// top-k1 image (the visibility-wise pool M^{d(k1)}).
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "filtering/image_voting.h"
#include "matching/match.h"
#include "model/views.h"

namespace cpfloc {

struct VisibilitySelection {
  std::vector<ImageVote> top_k_images;     // d(k): the first min(k, #ranked) ranked images,
                                           // less those the image distance rule skipped
  size_t num_top_k_skipped = 0;            // top-k images skipped by that rule
  std::vector<ImageVote> top_k1_images;    // d(k1)
  std::vector<uint32_t> confident;         // VC: indices into the pool, ascending
  std::vector<uint32_t> pool;              // M^{d(k1)}: indices into the pool, ascending
};

// Per-thread buffer: image -> rank among the top k1 (sized once to the image count, reset after).
struct VisibilityScratch {
  std::vector<uint32_t> image_rank;
};

// `ranked_images` as produced by VoteForImages (best first). k larger than the number of ranked
// images takes them all. Requires top_k <= top_k1. image_distance_threshold > 0 (the authors'
// rule, CascadeOptions): a top-k image whose votes' mean Hamming distance is above it is left
// out of d(k), and so its matches out of VC unless another top-k image sees them; it still
// counts towards k and stays in d(k1). `prefetch` and `gathered` (speed only, same result): as
// VoteForImages'.
void SelectVisibilityMatches(std::span<const Match> pool, const VisibilityView& visibility,
                             std::span<const ImageVote> ranked_images, uint32_t top_k,
                             uint32_t top_k1, double image_distance_threshold,
                             VisibilityScratch& scratch, VisibilitySelection& selection,
                             bool prefetch = true, const MatchVisibility* gathered = nullptr);

}  // namespace cpfloc
