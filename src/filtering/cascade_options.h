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
  uint32_t min_votes = 3;                // images with fewer locally-unique votes dropped (step 5)
  uint32_t top_k = 20;                   // k: images whose matches form VC (step 6)
  uint32_t top_k1 = 100;                 // k1 >= k: images whose matches form the pool (step 6)
  uint32_t qsr_budget = 100;             // N: at most N matches selected by QSR (step 8, Eq. 10)
  uint32_t qsr_bins_x = 4;               // QSR bins across the image width (step 8)
  uint32_t qsr_bins_y = 4;               // QSR bins across the image height (step 8)
  double inferred_ratio = 0.33;          // beta: at most beta * N_VFC VFC-I in QSR (step 8)
  // Ablation "baseline voting" (paper Sec. 4.4): E(m) = w(h) only (the paper's Eq. 4, no
  // bilateral ratio test), no two-step selection: every VC match goes to the auxiliary selection.
  // The paper's best baseline used hamming_threshold = 11.
  bool baseline_voting = false;
  // Ablation "without QSR" (paper Sec. 4.4): the same numbers of VFC / VFC-I matches as QSR
  // would select, taken by score alone.
  bool spatial_reconfiguration = true;

  // InvalidArgument naming the first bad field, its value and the limit.
  Status Validate() const;

  static CascadeOptions Dubrovnik();  // also RobotCar (METHOD.md table)
  static CascadeOptions Aachen();     // tau 16, k1 50
  static CascadeOptions Sf0();        // B 128, tau 32, alpha 0.4, sigma 32
  // "dubrovnik", "robotcar", "aachen", "sf0"; InvalidArgument listing the known names otherwise.
  static StatusOr<CascadeOptions> PresetByName(std::string_view name);
  static std::span<const std::string_view> PresetNames();
};

}  // namespace cpfloc
