// Per-stage counts and timings of one query through METHOD.md steps 2-8.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "filtering/image_voting.h"

namespace cpfloc {

struct CascadeDiagnostics {
  size_t num_query_descriptors = 0;
  size_t num_zero_descriptors = 0;      // all-zero rows, left out of matching
  size_t num_matches = 0;               // step 2: h <= tau
  // Step 2's tau inside a pose prior's region (CascadeQuery::prior_hamming_slack); tau without one.
  uint32_t prior_hamming_threshold = 0;
  size_t num_ratio_test_passed = 0;     // step 3: t >= phi (all, in baseline voting)
  size_t num_pool = 0;                  // step 4: |M|
  size_t num_feature_confident = 0;     // step 4: |FC| (at the effective alpha)
  double effective_confidence_threshold = 0;  // step 4: alpha as steps 4-7 used it (min_feature_confident)
  bool lowered_alpha_retry = false;     // steps 5-11 ran again at the lowered alpha (the Localizer)
  size_t num_images_voted = 0;          // step 5: images with >= 1 vote
  size_t num_images_ranked = 0;         // step 5: images with >= min_votes votes
  std::vector<ImageVote> top_k_images;  // step 6: d(k), ids and scores S(d)
  size_t num_top_k_skipped = 0;         // step 6: top-k images the image distance rule skipped
  size_t num_visibility_confident = 0;  // step 6: |VC|
  size_t num_visibility_pool = 0;       // step 6: |M^{d(k1)}|
  size_t num_vfc = 0;                   // step 7
  size_t num_vnfc = 0;                  // step 7
  size_t num_vfc_inferred = 0;          // step 7: |VFC-I|
  size_t num_selected = 0;              // step 8: QSR selection size
  size_t num_selected_vfc = 0;          // step 8: N_VFC
  size_t num_selected_vfc_inferred = 0; // step 8
  std::vector<uint32_t> selected_per_bin;  // step 8: selected matches per QSR bin (row-major)
  // Wall time of each stage, milliseconds.
  double matching_ms = 0;
  double ratio_test_ms = 0;
  double scoring_ms = 0;
  double voting_ms = 0;
  double visibility_ms = 0;
  double two_step_ms = 0;
  double qsr_ms = 0;
};

}  // namespace cpfloc
