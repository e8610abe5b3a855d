#include "matching/hamming_ratio_test.h"

#include <algorithm>
#include <bit>
#include <limits>

namespace cpfloc {
namespace {

constexpr uint32_t kEmptySlot = std::numeric_limits<uint32_t>::max();

inline uint32_t HashPoint(uint32_t point_id, uint32_t shift) {
  return static_cast<uint32_t>((static_cast<uint64_t>(point_id) * 0x9E3779B97F4A7C15ull) >> shift);
}

}  // namespace

size_t ApplyBilateralHammingRatioTest(std::span<Match> matches, double image_ratio_threshold,
                                      RatioTestForm form, RatioTestScratch& scratch) {
  if (matches.empty()) return 0;

  // Q(p) aggregates in an open-addressing table of at least twice the number of matches.
  const size_t capacity = std::bit_ceil(std::max<size_t>(16, 2 * matches.size()));
  const uint32_t shift = 64 - static_cast<uint32_t>(std::countr_zero(capacity));
  scratch.point_slots.assign(capacity, {kEmptySlot, 0, 0});
  scratch.match_point_slot.resize(matches.size());
  const size_t mask = capacity - 1;

  uint32_t max_query = 0;
  for (const Match& m : matches) max_query = std::max(max_query, m.query_index);
  scratch.query_sums.assign(static_cast<size_t>(max_query) + 1, 0);
  scratch.query_counts.assign(static_cast<size_t>(max_query) + 1, 0);

  for (size_t i = 0; i < matches.size(); ++i) {
    const Match& m = matches[i];
    size_t slot = HashPoint(m.point_id, shift);
    while (true) {
      RatioTestScratch::PointSlot& s = scratch.point_slots[slot];
      if (s.point_id == m.point_id) break;
      if (s.point_id == kEmptySlot) {
        s.point_id = m.point_id;
        break;
      }
      slot = (slot + 1) & mask;
    }
    scratch.point_slots[slot].sum += m.hamming_distance;
    scratch.point_slots[slot].count += 1;
    scratch.match_point_slot[i] = static_cast<uint32_t>(slot);
    scratch.query_sums[m.query_index] += m.hamming_distance;
    scratch.query_counts[m.query_index] += 1;
  }

  size_t num_passed = 0;
  for (size_t i = 0; i < matches.size(); ++i) {
    Match& m = matches[i];
    const RatioTestScratch::PointSlot& slot = scratch.point_slots[scratch.match_point_slot[i]];
    const double q_count = slot.count;
    const double p_count = scratch.query_counts[m.query_index];
    const double q_sum = slot.sum, p_sum = scratch.query_sums[m.query_index];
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
