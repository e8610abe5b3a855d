// METHOD.md step 7 / paper Eq. 7-9: two-step selection of the VC matches.
//   VFC   = VC matches with E >= alpha;  VNFC = VC \ VFC
//   for d in d(k): w_VFC^d, w_VNFC^d = numbers of VFC / VNFC matches whose point d sees
//   E'(m) = E(m) + sum_{d in d(k), d sees p} (alpha/2) ln(1 + w_VFC^d / w_VNFC^d)   (m in VNFC)
//   VFC-I = VNFC matches with E' >= alpha
// The counts are of matches (a descriptor with two VC matches both seen by d counts twice).
// Every d that enters a VNFC match's sum sees that match, so w_VNFC^d >= 1 there.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "filtering/match_visibility.h"

#include "filtering/image_voting.h"
#include "matching/match.h"
#include "model/views.h"

namespace cpfloc {

struct ImageMatchCounts {
  uint32_t image_id = 0;
  uint32_t num_vfc = 0;   // w_VFC^d
  uint32_t num_vnfc = 0;  // w_VNFC^d
};

struct TwoStepSelection {
  std::vector<uint32_t> vfc;           // indices into the pool, ascending
  std::vector<uint32_t> vnfc;          // indices into the pool, ascending
  std::vector<uint32_t> vfc_inferred;  // VFC-I, a subset of vnfc, ascending
  std::vector<ImageMatchCounts> image_counts;  // one per top-k image, in rank order
};

struct TwoStepScratch {
  std::vector<uint32_t> image_slot;  // image -> position in d(k); sized once, reset after use
};

// Sets updated_score of every VNFC match to E'(m) and of every VFC match to E(m).
// `confident` are the VC indices into `pool` (SelectVisibilityMatches). `gathered` (speed only,
// same result): as VoteForImages'.
void SelectTwoStep(std::span<Match> pool, const VisibilityView& visibility,
                   std::span<const ImageVote> top_k_images, std::span<const uint32_t> confident,
                   double confidence_threshold, TwoStepScratch& scratch,
                   TwoStepSelection& selection, const MatchVisibility* gathered = nullptr);

// Ablation "baseline voting": no two-step selection; every VC match is taken as VFC.
void SelectAllVisibilityConfident(std::span<const uint32_t> confident,
                                  TwoStepSelection& selection);

}  // namespace cpfloc
