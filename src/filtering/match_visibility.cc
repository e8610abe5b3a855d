#include "filtering/match_visibility.h"

#include <algorithm>
#include <array>

namespace cpfloc {

void MatchVisibility::Gather(std::span<const Match> pool, const VisibilityView& visibility) {
  const size_t n = pool.size();
  // Keys: point id in the high 32 bits, match index in the low; an LSD radix sort on the point
  // bits (11 per pass, as many passes as the model's point ids need) keeps equal points in match
  // order.
  keys_.resize(n);
  uint32_t max_point = 0;
  for (size_t i = 0; i < n; ++i) {
    keys_[i] = (uint64_t{pool[i].point_id} << 32) | i;
    max_point = std::max(max_point, pool[i].point_id);
  }
  sorted_.resize(n);
  constexpr int kDigitBits = 11;
  constexpr size_t kBuckets = size_t{1} << kDigitBits;
  for (int shift = 32; shift < 64 && (uint64_t{max_point} >> (shift - 32)) != 0; shift += kDigitBits) {
    std::array<uint32_t, kBuckets> counts{};
    for (uint64_t key : keys_) ++counts[(key >> shift) & (kBuckets - 1)];
    uint32_t sum = 0;
    for (uint32_t& c : counts) {
      const uint32_t here = c;
      c = sum;
      sum += here;
    }
    for (uint64_t key : keys_) sorted_[counts[(key >> shift) & (kBuckets - 1)]++] = key;
    keys_.swap(sorted_);
  }

  // Per match its list's range (the offsets read in ascending point order, prefetched a few
  // matches ahead), then the lists (their ids likewise).
  constexpr size_t kOffsetsAhead = 64, kIdsAhead = 32;
  ranges_.resize(n);
  offsets_.assign(n + 1, 0);
  const uint32_t* point_offsets = visibility.point_image_offsets.data();
  for (size_t k = 0; k < n; ++k) {
    if (k + kOffsetsAhead < n) {
      const uint32_t ahead = static_cast<uint32_t>(keys_[k + kOffsetsAhead] >> 32);
      if (ahead < visibility.num_points) __builtin_prefetch(point_offsets + ahead);
    }
    const uint32_t point = static_cast<uint32_t>(keys_[k] >> 32);
    ranges_[k] = point < visibility.num_points
                     ? std::pair<uint32_t, uint32_t>{point_offsets[point], point_offsets[point + 1]}
                     : std::pair<uint32_t, uint32_t>{0, 0};
    offsets_[static_cast<uint32_t>(keys_[k]) + 1] = ranges_[k].second - ranges_[k].first;
  }
  for (size_t i = 0; i < n; ++i) offsets_[i + 1] += offsets_[i];
  images_.resize(offsets_[n]);
  const bool ids16 = !visibility.point_image_ids16.empty();
  for (size_t k = 0; k < n; ++k) {
    if (k + kIdsAhead < n) {
      const uint32_t ahead = ranges_[k + kIdsAhead].first;
      if (ids16) __builtin_prefetch(visibility.point_image_ids16.data() + ahead);
      else __builtin_prefetch(visibility.point_image_ids32.data() + ahead);
    }
    const auto [begin, end] = ranges_[k];
    uint32_t* out = images_.data() + offsets_[static_cast<uint32_t>(keys_[k])];
    if (ids16) {
      for (uint32_t j = begin; j < end; ++j) *out++ = visibility.point_image_ids16[j];
    } else {
      for (uint32_t j = begin; j < end; ++j) *out++ = visibility.point_image_ids32[j];
    }
  }
}

}  // namespace cpfloc
