#include "matching/point_order.h"

#include <algorithm>
#include <array>
#include <bit>

namespace cpfloc {

void SortMatchesByPoint(std::span<const Match> matches, std::vector<uint64_t>* keys,
                        std::vector<uint64_t>* buffer) {
  const size_t n = matches.size();
  keys->resize(n);
  buffer->resize(n);
  uint32_t max_point = 0;
  for (size_t i = 0; i < n; ++i) {
    (*keys)[i] = (uint64_t{matches[i].point_id} << 32) | i;
    max_point = std::max(max_point, matches[i].point_id);
  }
  // As few passes as the ids need, digits of at most 12 bits (a 16 KB histogram): 21-bit ids
  // (Dubrovnik size) in two passes of 11 bits, 24-bit ids (10 M points) in two of 12.
  constexpr int kMaxDigitBits = 12;
  const int id_bits = std::bit_width(max_point);
  const int passes = (id_bits + kMaxDigitBits - 1) / kMaxDigitBits;
  if (passes == 0) return;
  const int digit_bits = (id_bits + passes - 1) / passes;
  const uint64_t digit_mask = (uint64_t{1} << digit_bits) - 1;
  std::array<uint32_t, size_t{1} << kMaxDigitBits> counts;
  for (int pass = 0; pass < passes; ++pass) {
    const int shift = 32 + pass * digit_bits;
    std::fill(counts.begin(), counts.begin() + (digit_mask + 1), 0u);
    for (uint64_t key : *keys) ++counts[(key >> shift) & digit_mask];
    uint32_t sum = 0;
    for (size_t d = 0; d <= digit_mask; ++d) {
      const uint32_t here = counts[d];
      counts[d] = sum;
      sum += here;
    }
    for (uint64_t key : *keys) (*buffer)[counts[(key >> shift) & digit_mask]++] = key;
    keys->swap(*buffer);
  }
}

void KeepSortedKeys(std::span<const uint64_t> keys, std::span<const uint32_t> kept_from,
                    std::vector<uint32_t>* old_to_new, std::vector<uint64_t>* kept_keys) {
  constexpr uint32_t kDropped = 0xFFFFFFFFu;
  old_to_new->assign(keys.size(), kDropped);
  for (size_t j = 0; j < kept_from.size(); ++j) {
    if (kept_from[j] < keys.size()) (*old_to_new)[kept_from[j]] = static_cast<uint32_t>(j);
  }
  kept_keys->clear();
  for (uint64_t key : keys) {
    const uint32_t j = (*old_to_new)[KeyMatch(key)];
    if (j != kDropped) kept_keys->push_back((key & 0xFFFFFFFF00000000ull) | j);
  }
}

}  // namespace cpfloc
