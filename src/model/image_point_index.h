// The image -> point direction of the visibility graph: the points each map image sees. The
// file stores only point -> images (METHOD.md's visibility graph, ~2 B per observation); this
// index is derived from it when a model is opened, for the pose prior's step-2 slack
// (filtering/prior_region_matching.h), which must know every point of the prior's images
// before the inverted lists are scanned.
//
// Compact: an image's point ids ascend, so each is stored as its gap from the previous one in
// 16 bits; a gap that does not fit is the escape 0xFFFF followed by the id's high and low 16
// bits. At Dubrovnik scale (1.89 M points seen by ~5 images each, ~1,600 points per image) that
// is ~2 B per observation, the visibility graph's own size, instead of 4 B for plain ids.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "model/views.h"

namespace cpfloc {

class ImagePointIndex {
 public:
  ImagePointIndex() = default;
  // O(observations), two passes over the visibility graph; no temporary of its size.
  static ImagePointIndex Build(const VisibilityView& visibility);

  bool empty() const { return offsets_.empty(); }
  uint32_t num_images() const { return offsets_.empty() ? 0 : static_cast<uint32_t>(offsets_.size() - 1); }
  // 16-bit codes stored: one per observation, three for an escaped one.
  size_t num_codes() const { return codes_.size(); }
  // Heap bytes held (reported by `cpfloc inspect` and the server's model memory).
  size_t bytes() const { return offsets_.capacity() * sizeof(size_t) + codes_.capacity() * sizeof(uint16_t); }

  // Calls f(point) for every point `image` (< num_images()) sees, in ascending point order.
  template <typename F>
  void ForEachPoint(uint32_t image, F&& f) const {
    const uint16_t* code = codes_.data() + offsets_[image];
    const uint16_t* const end = codes_.data() + offsets_[image + 1];
    uint32_t point = 0;
    while (code < end) {
      if (*code == kEscape) {
        point = (static_cast<uint32_t>(code[1]) << 16) | code[2];
        code += 3;
      } else {
        point += *code++;
      }
      f(point);
    }
  }

 private:
  static constexpr uint16_t kEscape = 0xFFFF;

  std::vector<size_t> offsets_;  // num_images + 1, into codes_
  std::vector<uint16_t> codes_;
};

}  // namespace cpfloc
