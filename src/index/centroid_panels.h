// Centroids laid out for the distance kernels: grouped (a group is one coarse cell's words, or
// all coarse centroids), each group transposed into panels of 8 with padding slots whose score
// can never win. Built once per vocabulary (quantizer) or per k-means iteration (training).
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "index/distance_kernels.h"

namespace cpfloc::index_internal {

// Squared norm given to padding slots: larger than any real score (|c|^2 <= 128 * 255^2 and
// -2 x.c >= -2 * 128 * 255^2), finite so that arithmetic on it stays well defined.
inline constexpr float kPaddingNorm = 1e30f;

class CentroidPanels {
 public:
  CentroidPanels() = default;
  // `centroids` is num_centroids x 128 row-major; group g holds centroids
  // [group_offsets[g], group_offsets[g+1]). group_offsets must be non-decreasing, start at 0 and
  // end at num_centroids (checked by callers).
  CentroidPanels(std::span<const float> centroids, std::span<const uint32_t> group_offsets);

  uint32_t num_groups() const { return static_cast<uint32_t>(group_first_.size()); }
  uint32_t group_first(uint32_t g) const { return group_first_[g]; }
  uint32_t group_size(uint32_t g) const { return group_size_[g]; }
  uint32_t group_num_panels(uint32_t g) const {
    return group_panel_offsets_[g + 1] - group_panel_offsets_[g];
  }
  // Largest padded slot count of a group (a score row must hold this many floats).
  uint32_t max_group_slots() const { return max_group_slots_; }
  const float* group_panels(uint32_t g) const {
    return panels_.data() + static_cast<size_t>(group_panel_offsets_[g]) * kPanelFloats;
  }
  const float* group_norms(uint32_t g) const {
    return norms_.data() + static_cast<size_t>(group_panel_offsets_[g]) * kPanelWidth;
  }

 private:
  std::vector<float> panels_;
  std::vector<float> norms_;
  std::vector<uint32_t> group_panel_offsets_;
  std::vector<uint32_t> group_first_;
  std::vector<uint32_t> group_size_;
  uint32_t max_group_slots_ = 0;
};

// For each of `num_queries` float rows, the nearest centroid of group g: best_in_group[i] is the
// index within the group and best_score[i] = |c|^2 - 2 x.c (add |x|^2 for the squared distance).
// `score_rows` is scratch of at least kMaxTileQueries * max_group_slots() floats.
void NearestInGroup(const Kernels& kernels, const CentroidPanels& panels, uint32_t group,
                    const float* const* queries, size_t num_queries, uint32_t* best_in_group,
                    float* best_score, float* score_rows);

// uint8 descriptor -> float row.
inline void DescriptorToFloat(const uint8_t* descriptor, float* row) {
  for (int d = 0; d < kDim; ++d) row[d] = static_cast<float>(descriptor[d]);
}

}  // namespace cpfloc::index_internal
