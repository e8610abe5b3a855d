// Software prefetch of the visibility lists of points a loop will read a few matches ahead.
// Voting and the visibility selection read, per match, the point's offsets and then its image
// ids: two dependent random reads into arrays of a few MB to tens of MB at city scale, which
// the hardware prefetcher cannot predict.
#pragma once

#include <cstdint>

#include "model/views.h"

namespace cpfloc {

// Matches ahead whose offsets (kOffsetsAhead) and image ids (kIdsAhead) are prefetched.
inline constexpr size_t kVisibilityOffsetsAhead = 16;
inline constexpr size_t kVisibilityIdsAhead = 8;

inline void PrefetchVisibilityOffsets(const VisibilityView& visibility, uint32_t point) {
  if (point < visibility.num_points) __builtin_prefetch(visibility.point_image_offsets.data() + point);
}

// Reads the point's offset (prefetched kVisibilityOffsetsAhead earlier) and prefetches the
// first line of its image ids.
inline void PrefetchVisibilityIds(const VisibilityView& visibility, uint32_t point) {
  if (point >= visibility.num_points) return;
  const uint32_t begin = visibility.point_image_offsets[point];
  if (!visibility.point_image_ids16.empty()) {
    __builtin_prefetch(visibility.point_image_ids16.data() + begin);
  } else {
    __builtin_prefetch(visibility.point_image_ids32.data() + begin);
  }
}

}  // namespace cpfloc
