#include "model/image_point_index.h"

#include <algorithm>

namespace cpfloc {

ImagePointIndex ImagePointIndex::Build(const VisibilityView& visibility) {
  ImagePointIndex index;
  const uint32_t num_images = visibility.num_images;
  // Pass 1: each image's encoded length (points arrive in ascending order per image).
  std::vector<uint32_t> previous(num_images, 0);
  std::vector<size_t> cursor(num_images + 1, 0);  // lengths, then write positions
  for (uint32_t point = 0; point < visibility.num_points; ++point) {
    visibility.ForEachImage(point, [&](uint32_t image) {
      cursor[image + 1] += point - previous[image] >= kEscape ? 3 : 1;
      previous[image] = point;
    });
  }
  for (uint32_t image = 0; image < num_images; ++image) cursor[image + 1] += cursor[image];
  index.offsets_ = cursor;
  index.codes_.resize(cursor.back());
  // Pass 2: the codes.
  std::fill(previous.begin(), previous.end(), 0);
  for (uint32_t point = 0; point < visibility.num_points; ++point) {
    visibility.ForEachImage(point, [&](uint32_t image) {
      uint16_t* out = index.codes_.data() + cursor[image];
      const uint32_t gap = point - previous[image];
      if (gap >= kEscape) {
        out[0] = kEscape;
        out[1] = static_cast<uint16_t>(point >> 16);
        out[2] = static_cast<uint16_t>(point & 0xFFFF);
        cursor[image] += 3;
      } else {
        out[0] = static_cast<uint16_t>(gap);
        cursor[image] += 1;
      }
      previous[image] = point;
    });
  }
  return index;
}

}  // namespace cpfloc
