#include "matching/hamming_ratio_test.h"

#include <algorithm>
#include <limits>

#include "matching/point_order.h"

namespace cpfloc {

size_t ApplyBilateralHammingRatioTest(std::span<Match> matches, double image_ratio_threshold,
                                      RatioTestForm form, RatioTestScratch& scratch) {
  scratch.point_order.clear();  // (callers reuse it: see RatioTestScratch)
  if (matches.empty()) return 0;
  // Q(p) aggregates over the runs of equal points in point order (a radix sort, instead of an
  // open-addressing table whose probes were most of this step's time).
  SortMatchesByPoint(matches, &scratch.point_order, &scratch.sort_buffer);
  // match_point_sum holds each match's distance until its run is summed (a run is read whole
  // before it is written): the runs read the distances at random, from 4 bytes per match.
  scratch.match_point_sum.resize(matches.size());
  scratch.match_point_count.resize(matches.size());
  for (size_t i = 0; i < matches.size(); ++i) scratch.match_point_sum[i] = matches[i].hamming_distance;
  const std::vector<uint64_t>& order = scratch.point_order;
  for (size_t begin = 0; begin < order.size();) {
    const uint32_t point = KeyPoint(order[begin]);
    size_t end = begin;
    uint32_t sum = 0;
    for (; end < order.size() && KeyPoint(order[end]) == point; ++end) {
      sum += scratch.match_point_sum[KeyMatch(order[end])];
    }
    for (size_t k = begin; k < end; ++k) {
      scratch.match_point_sum[KeyMatch(order[k])] = sum;
      scratch.match_point_count[KeyMatch(order[k])] = static_cast<uint32_t>(end - begin);
    }
    begin = end;
  }
  uint32_t max_query = 0;
  for (const Match& m : matches) max_query = std::max(max_query, m.query_index);
  scratch.query_sums.assign(static_cast<size_t>(max_query) + 1, 0);
  scratch.query_counts.assign(static_cast<size_t>(max_query) + 1, 0);
  for (const Match& m : matches) {
    scratch.query_sums[m.query_index] += m.hamming_distance;
    scratch.query_counts[m.query_index] += 1;
  }
  size_t num_passed = 0;
  for (size_t i = 0; i < matches.size(); ++i) {
    Match& m = matches[i];
    const double q_count = scratch.match_point_count[i];
    const double p_count = scratch.query_counts[m.query_index];
    const double q_sum = scratch.match_point_sum[i], p_sum = scratch.query_sums[m.query_index];
    const double h = m.hamming_distance;
    bool passed = false;
    if (form == RatioTestForm::kOffsetAllDistances) {
      const double shifted = h + kRatioTestDistanceOffset;
      m.image_ratio = (q_sum + kRatioTestDistanceOffset * q_count) / (shifted * q_count * q_count);
      m.model_ratio = (p_sum + kRatioTestDistanceOffset * p_count) / (shifted * p_count);
      passed = m.image_ratio >= image_ratio_threshold;
    } else {
      m.image_ratio = h > 0 ? q_sum / (h * q_count * q_count) : std::numeric_limits<double>::infinity();
      m.model_ratio = p_sum / (p_count * (h + 1.0));
      passed = image_ratio_threshold * h * q_count * q_count <= q_sum;
    }
    m.bilateral_score = passed ? m.model_ratio : 0.0;
    num_passed += passed ? 1 : 0;
  }
  return num_passed;
}

}  // namespace cpfloc
