#include "filtering/match_visibility.h"

#include "matching/point_order.h"

namespace cpfloc {

void MatchVisibility::Gather(std::span<const Match> pool, const VisibilityView& visibility,
                             std::span<const uint64_t> point_order) {
  const size_t n = pool.size();
  // The caller's keys as they are (no copy), else sorted here.
  std::span<const uint64_t> keys = point_order;
  if (keys.size() != n) {
    SortMatchesByPoint(pool, &keys_, &sorted_);
    keys = keys_;
  }

  // Per match its list's range (the offsets read in ascending point order, prefetched a few
  // matches ahead), then the lists (their ids likewise).
  constexpr size_t kOffsetsAhead = 64, kIdsAhead = 32;
  ranges_.resize(n);
  offsets_.assign(n + 1, 0);
  const uint32_t* point_offsets = visibility.point_image_offsets.data();
  for (size_t k = 0; k < n; ++k) {
    if (k + kOffsetsAhead < n) {
      const uint32_t ahead = KeyPoint(keys[k + kOffsetsAhead]);
      if (ahead < visibility.num_points) __builtin_prefetch(point_offsets + ahead);
    }
    const uint32_t point = KeyPoint(keys[k]);
    ranges_[k] = point < visibility.num_points
                     ? std::pair<uint32_t, uint32_t>{point_offsets[point], point_offsets[point + 1]}
                     : std::pair<uint32_t, uint32_t>{0, 0};
    offsets_[KeyMatch(keys[k]) + 1] = ranges_[k].second - ranges_[k].first;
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
    uint32_t* out = images_.data() + offsets_[KeyMatch(keys[k])];
    if (ids16) {
      for (uint32_t j = begin; j < end; ++j) *out++ = visibility.point_image_ids16[j];
    } else {
      for (uint32_t j = begin; j < end; ++j) *out++ = visibility.point_image_ids32[j];
    }
  }
}

}  // namespace cpfloc
