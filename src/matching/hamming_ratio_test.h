// METHOD.md step 3: the bilateral Hamming ratio test (paper Eq. 1-3).
//
// With Q(p) = query descriptors matched to point p and P(q) = points matched to descriptor q
// (all matches of step 2, i.e. h <= tau, before any rejection), the paper writes
//   image side  t(m)  = sum_{j in Q(p)} h(s_j, s_p) / ( h(s_q, s_p) |Q(p)|^2 )
//   model side  t'(m) = sum_{j in P(q)} h(s_q, s_j) / ( h(s_q, s_p) |P(q)| )
//   T(m) = t'(m) if t(m) >= phi, else 0,
// which divides by zero for an exact match (h = 0). Two forms avoid that:
//
// kOffsetAllDistances (our default): every distance of both ratios is shifted by
//   kRatioTestDistanceOffset = 1, numerators included. Ratios of equal distances are unchanged,
//   |Q(p)| = 1 gives t = 1 and |P(q)| = 1 gives t' = 1 as in the paper's form, and an exact match
//   ranks best.
// kPaperWithAuthorsGuards (the `paper` preset): the authors' public matching code
//   (cascaded_parallel_filtering.cc). The image side is the paper's t(m) >= phi multiplied out,
//   phi h(m) |Q(p)|^2 <= sum_{Q(p)} h, so an exact match passes with no offset (the authors
//   compare h |Q|^2 / sum h with 1 / phi, which is 0 / 0 when every distance is 0; we read that
//   case as 0 <= 0, a pass). The model side is t'(m) = mean_{P(q)} h / (h(m) + 1), +1 on the
//   denominator only: a point matched by one descriptor gets t' = h / (h + 1) (0 for an exact
//   unique match, which then scores E = 0 and leaves the pool), not 1.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "matching/match.h"

namespace cpfloc {

inline constexpr uint32_t kRatioTestDistanceOffset = 1;

enum class RatioTestForm {
  kOffsetAllDistances,      // h + 1 everywhere (default)
  kPaperWithAuthorsGuards,  // the paper's ratios, the authors' h = 0 guards (`paper` preset)
};

// Reusable per-query buffers (one per thread); sized by the number of matches, not the model.
struct RatioTestScratch {
  // After a call: the matches' (point, index) keys sorted by point (matching/point_order.h; the
  // cascade keeps them for the visibility gather instead of sorting the pool again).
  std::vector<uint64_t> point_order;
  std::vector<uint64_t> sort_buffer;
  std::vector<uint32_t> match_point_sum;    // per match: sum of h over Q(p) of its point
  std::vector<uint32_t> match_point_count;  // per match: |Q(p)|
  std::vector<uint32_t> query_sums;         // sum of h over P(q), by query index
  std::vector<uint32_t> query_counts;       // |P(q)|
};

// Fills image_ratio, model_ratio and bilateral_score of every match (the set Q(p), P(q) is the
// whole span). Rejected matches (t < image_ratio_threshold) get bilateral_score 0 and stay in the
// span; step 4 drops them from the pool. Returns the number of matches with t >= phi. In the
// paper's form an exact match has image_ratio +infinity (it always passes).
size_t ApplyBilateralHammingRatioTest(std::span<Match> matches, double image_ratio_threshold,
                                      RatioTestForm form, RatioTestScratch& scratch);

}  // namespace cpfloc
