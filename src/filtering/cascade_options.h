// Parameters of the matching and filtering cascade (METHOD.md online steps 2-8), with the paper's
// Dubrovnik defaults. Geometry parameters (PFL, theta, RANSAC) belong to the geometry stage.
#pragma once

#include <cstdint>
#include <span>
#include <string_view>

#include "util/status.h"

namespace cpfloc {

struct CascadeOptions {
  uint32_t signature_bits = 64;          // B: Hamming-embedding bits (step 1); 64 or 128
  uint32_t hamming_threshold = 19;       // tau: match if h <= tau (step 2); w(h) = 0 above (Eq. 4)
  double image_ratio_threshold = 0.3;    // phi: reject m if t(m) < phi (step 3, Eq. 1 and 3)
  double gaussian_sigma = 16.0;          // sigma = B/4 of w(h) (step 4, Eq. 4)
  double confidence_threshold = 0.8;     // alpha: FC = {E >= alpha} (step 4), VFC / VFC-I (step 7)
  // Beyond the paper: when fewer than this many pool matches reach alpha (noisy descriptors: E is
  // low for correct and wrong matches alike), steps 4-7 use the score of the
  // min_feature_confident-th best match instead, so that the best-scored matches still vote and
  // can be selected; where alpha already keeps this many, nothing changes. 0 = the paper's fixed
  // alpha (the `paper` preset). CascadeDiagnostics::effective_confidence_threshold says which.
  uint32_t min_feature_confident = 100;
  uint32_t min_votes = 3;                // images with fewer locally-unique votes dropped (step 5)
  uint32_t top_k = 20;                   // k: images whose matches form VC (step 6)
  uint32_t top_k1 = 100;                 // k1 >= k: images whose matches form the pool (step 6)
  uint32_t qsr_budget = 100;             // N: at most N matches selected by QSR (step 8, Eq. 10)
  uint32_t qsr_bins_x = 4;               // QSR bins across the image width (step 8)
  uint32_t qsr_bins_y = 4;               // QSR bins across the image height (step 8)
  double inferred_ratio = 0.33;          // beta: at most beta * N_VFC VFC-I in QSR (step 8)
  // Step 3, how the ratios avoid dividing by h = 0 (matching/hamming_ratio_test.h): true, +1 on
  // every distance of both ratios (ours); false, the paper's Eq. 1-2 with the authors' guards
  // (image side multiplied out, t' = mean h / (h + 1)), as in the `paper` preset.
  bool ratio_test_offset = true;
  // Steps 6-7, a rule of the authors' code that the paper does not state: a top-k image whose
  // votes average a Hamming distance above this is skipped (it still counts towards k; the
  // pool's top-k1 is unaffected). The authors use 24; 0 disables it (default). Every vote has
  // h <= tau, so at tau <= 24 (Dubrovnik, Aachen) the authors' 24 can never skip an image.
  double image_distance_threshold = 0.0;
  // Ablation "baseline voting" (paper Sec. 4.4): E(m) = w(h) only (the paper's Eq. 4, no
  // bilateral ratio test), no two-step selection: every VC match goes to the auxiliary selection.
  bool baseline_voting = false;
  // tau of the baseline voting: the paper's best baseline threshold (Sec. 4.4, "best
  // performance when setting the threshold to 11"); replaces hamming_threshold in steps 2 and 4
  // when baseline_voting is set.
  uint32_t baseline_hamming_threshold = 11;
  // Ablation "without QSR" (paper Sec. 4.4): the same numbers of VFC / VFC-I matches as QSR
  // would select, taken by score alone.
  bool spatial_reconfiguration = true;
  // Implementation only (the matches are the same either way; matching/inverted_file_matcher.h):
  // scan each touched inverted list once for all query descriptors of its word (false: once per
  // descriptor, the original loop), and use the AVX-512 VPOPCNTQ scan where the CPU has it.
  bool grouped_matching = true;
  bool matching_simd = true;
  // Implementation only: software prefetch of the visibility lists in voting and the visibility
  // selection (filtering/visibility_prefetch.h); same votes and pool either way.
  bool visibility_prefetch = true;
  // Implementation only: gather the pool's visibility lists once per query in point order
  // (filtering/match_visibility.h) for voting, the visibility and the two-step selection;
  // false reads the graph in each (with visibility_prefetch). Same votes and pool either way.
  bool gather_visibility = true;
  // Implementation only: threads of the matching stage (LocalizerOptions::intra_query_threads
  // sets it); 1 = the calling thread.
  uint32_t matching_threads = 1;

  // InvalidArgument naming the first bad field, its value and the limit.
  Status Validate() const;
  // tau as steps 2 and 4 use it: baseline_hamming_threshold in baseline voting.
  uint32_t effective_hamming_threshold() const {
    return baseline_voting ? baseline_hamming_threshold : hamming_threshold;
  }

  static CascadeOptions Dubrovnik();  // also RobotCar (METHOD.md table)
  static CascadeOptions Aachen();     // tau 16, k1 50
  static CascadeOptions Sf0();        // B 128, tau 32, alpha 0.4, sigma 32
  // "dubrovnik", "robotcar", "aachen", "sf0"; InvalidArgument listing the known names otherwise.
  static StatusOr<CascadeOptions> PresetByName(std::string_view name);
  static std::span<const std::string_view> PresetNames();
};

}  // namespace cpfloc
