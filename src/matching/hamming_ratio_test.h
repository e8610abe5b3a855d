// METHOD.md step 3: the bilateral Hamming ratio test (paper Eq. 1-3).
//
// With Q(p) = query descriptors matched to point p and P(q) = points matched to descriptor q
// (all matches of step 2, i.e. h <= tau, before any rejection):
//   image side  t(m)  = sum_{j in Q(p)} h~(s_j, s_p) / ( h~(s_q, s_p) |Q(p)|^2 )
//   model side  t'(m) = sum_{j in P(q)} h~(s_q, s_j) / ( h~(s_q, s_p) |P(q)| )
//   T(m) = t'(m) if t(m) >= phi, else 0
// where h~ = h + kRatioTestDistanceOffset. The paper writes h itself, which divides by zero for an
// exact match (h = 0) and, for a point matched by a single exact descriptor, gives 0/0. We shift
// every distance of both ratios by +1 (the authors' public code guards its denominator with h + 1):
// this keeps the ratios finite, keeps |Q(p)| = 1 at t = 1 and |P(q)| = 1 at t' = 1 as in the
// paper's form, leaves ratios of equal distances unchanged, and ranks an exact match best.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "matching/match.h"

namespace cpfloc {

inline constexpr uint32_t kRatioTestDistanceOffset = 1;

// Reusable per-query buffers (one per thread); sized by the number of matches, not the model.
struct RatioTestScratch {
  struct PointSlot {
    uint32_t point_id;  // or kEmpty
    uint32_t sum;       // sum of h~ over Q(p)
    uint32_t count;     // |Q(p)|
  };
  std::vector<PointSlot> point_slots;       // open-addressing table keyed by point id
  std::vector<uint32_t> match_point_slot;   // slot of each match's point
  std::vector<uint32_t> query_sums;         // sum of h~ over P(q), by query index
  std::vector<uint32_t> query_counts;       // |P(q)|
};

// Fills image_ratio, model_ratio and bilateral_score of every match (the set Q(p), P(q) is the
// whole span). Rejected matches (t < image_ratio_threshold) get bilateral_score 0 and stay in the
// span; step 4 drops them from the pool. Returns the number of matches with t >= phi.
size_t ApplyBilateralHammingRatioTest(std::span<Match> matches, double image_ratio_threshold,
                                      RatioTestScratch& scratch);

}  // namespace cpfloc
