#include "index/centroid_panels.h"

#include <algorithm>

namespace cpfloc::index_internal {

CentroidPanels::CentroidPanels(std::span<const float> centroids,
                               std::span<const uint32_t> group_offsets) {
  const uint32_t num_groups = group_offsets.empty() ? 0 : group_offsets.size() - 1;
  group_panel_offsets_.assign(num_groups + 1, 0);
  group_first_.resize(num_groups);
  group_size_.resize(num_groups);
  for (uint32_t g = 0; g < num_groups; ++g) {
    group_first_[g] = group_offsets[g];
    group_size_[g] = group_offsets[g + 1] - group_offsets[g];
    const uint32_t panels = (group_size_[g] + kPanelWidth - 1) / kPanelWidth;
    group_panel_offsets_[g + 1] = group_panel_offsets_[g] + panels;
    max_group_slots_ = std::max(max_group_slots_, panels * kPanelWidth);
  }
  const size_t total_panels = group_panel_offsets_.back();
  panels_.assign(total_panels * kPanelFloats, 0.0f);
  norms_.assign(total_panels * kPanelWidth, kPaddingNorm);
  for (uint32_t g = 0; g < num_groups; ++g) {
    float* panels = panels_.data() + static_cast<size_t>(group_panel_offsets_[g]) * kPanelFloats;
    float* norms = norms_.data() + static_cast<size_t>(group_panel_offsets_[g]) * kPanelWidth;
    for (uint32_t i = 0; i < group_size_[g]; ++i) {
      const float* c = centroids.data() + static_cast<size_t>(group_first_[g] + i) * kDim;
      float* panel = panels + static_cast<size_t>(i / kPanelWidth) * kPanelFloats;
      const uint32_t lane = i % kPanelWidth;
      double norm = 0.0;
      for (int d = 0; d < kDim; ++d) {
        panel[d * kPanelWidth + lane] = c[d];
        norm += static_cast<double>(c[d]) * c[d];
      }
      norms[i] = static_cast<float>(norm);
    }
  }
}

void NearestInGroup(const Kernels& kernels, const CentroidPanels& panels, uint32_t group,
                    const float* const* queries, size_t num_queries, uint32_t* best_in_group,
                    float* best_score, float* score_rows) {
  const uint32_t num_panels = panels.group_num_panels(group);
  const uint32_t slots = num_panels * kPanelWidth;
  const float* group_panels = panels.group_panels(group);
  const float* norms = panels.group_norms(group);
  for (size_t i = 0; i < num_queries; i += kMaxTileQueries) {
    const int n = static_cast<int>(std::min<size_t>(kMaxTileQueries, num_queries - i));
    kernels.score_tile(queries + i, n, group_panels, static_cast<int>(num_panels), norms, -2.0f,
                       score_rows, slots);
    for (int q = 0; q < n; ++q) {
      const float* row = score_rows + static_cast<size_t>(q) * slots;
      const uint32_t best = kernels.arg_min(row, slots);
      best_in_group[i + q] = best;
      best_score[i + q] = row[best];
    }
  }
}

}  // namespace cpfloc::index_internal
