#include "matching/point_order.h"

#include <algorithm>
#include <array>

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
  constexpr int kDigitBits = 11;
  constexpr size_t kBuckets = size_t{1} << kDigitBits;
  for (int shift = 32; shift < 64 && (uint64_t{max_point} >> (shift - 32)) != 0; shift += kDigitBits) {
    std::array<uint32_t, kBuckets> counts{};
    for (uint64_t key : *keys) ++counts[(key >> shift) & (kBuckets - 1)];
    uint32_t sum = 0;
    for (uint32_t& c : counts) {
      const uint32_t here = c;
      c = sum;
      sum += here;
    }
    for (uint64_t key : *keys) (*buffer)[counts[(key >> shift) & (kBuckets - 1)]++] = key;
    keys->swap(*buffer);
  }
}

}  // namespace cpfloc
