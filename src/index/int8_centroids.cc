#include "index/int8_centroids.h"

#include <algorithm>
#include <cmath>

namespace cpfloc::index_internal {
namespace {

// Score of padding slots: above any real A (|A| < 2^25 for components in [0, 255]).
constexpr float kPaddingNorm = 1e30f;
// Float rounding of A (each of its 4 operations on values < 2^25 rounds by < 2) and of the bound.
constexpr double kScoreSlack = 32.0;

// The rows of one tile: queries[ids[begin ..]], up to kInt8TileQueries of them.
struct TileRows {
  int n = 0;
  const uint8_t* bytes[kInt8TileQueries];
  const int16_t* widened[kInt8TileQueries];
  int32_t sums[kInt8TileQueries];
};
TileRows GatherTile(const Int8Query* queries, const uint32_t* ids, size_t begin, size_t num_ids) {
  TileRows tile;
  tile.n = static_cast<int>(std::min<size_t>(kInt8TileQueries, num_ids - begin));
  for (int q = 0; q < tile.n; ++q) {
    const Int8Query& query = queries[ids[begin + q]];
    tile.bytes[q] = query.bytes;
    tile.widened[q] = query.widened;
    tile.sums[q] = query.sum;
  }
  return tile;
}

// Sorted insertion of (score, index) into the k best so far (*filled of them); strict < keeps
// the earlier index first on ties, so indices offered in ascending order give the lexicographic
// (score, index) order.
inline void InsertIntoBest(double score, uint32_t index, uint32_t k, uint32_t* filled,
                           uint32_t* best, double* best_score) {
  if (*filled == k && !(score < best_score[k - 1])) return;
  uint32_t pos = *filled < k ? (*filled)++ : k - 1;
  while (pos > 0 && score < best_score[pos - 1]) {
    best[pos] = best[pos - 1];
    best_score[pos] = best_score[pos - 1];
    --pos;
  }
  best[pos] = index;
  best_score[pos] = score;
}

}  // namespace

bool Int8Centroids::CentroidsFitInt8(std::span<const float> centroids) {
  for (const float v : centroids) {
    if (!(v >= 0.0f && v <= 255.0f)) return false;  // also rejects NaN
  }
  return true;
}

Int8Centroids::Int8Centroids(std::span<const float> centroids,
                             std::span<const uint32_t> group_offsets) {
  const uint32_t num_groups = group_offsets.empty() ? 0 : group_offsets.size() - 1;
  group_panel_offsets_.assign(num_groups + 1, 0);
  group_first_.resize(num_groups);
  group_size_.resize(num_groups);
  group_spread_.assign(num_groups, 0.0);
  for (uint32_t g = 0; g < num_groups; ++g) {
    group_first_[g] = group_offsets[g];
    group_size_[g] = group_offsets[g + 1] - group_offsets[g];
    const uint32_t panels = (group_size_[g] + kInt8PanelWidth - 1) / kInt8PanelWidth;
    group_panel_offsets_[g + 1] = group_panel_offsets_[g] + panels;
    max_group_slots_ = std::max(max_group_slots_, panels * kInt8PanelWidth);
  }
  const size_t total_panels = group_panel_offsets_.back();
  const size_t num_centroids = centroids.size() / kDim;
  panels_.assign(total_panels * kInt8PanelBytes, 0);
  slot_exact_norm_.assign(total_panels * kInt8PanelWidth, kExactPaddingNorm);
  integral_ = std::all_of(centroids.begin(), centroids.end(),
                          [](float v) { return v == std::nearbyint(v); });
  if (integral_) {
    // low = 0 everywhere: one shared block of zeros instead of two copies of the set.
    slot_integral_norm_.assign(total_panels * kInt8PanelWidth, kIntegralPaddingNorm);
    const uint32_t max_size =
        num_groups == 0 ? 0 : *std::max_element(group_size_.begin(), group_size_.end());
    zero_low_panels_.assign(static_cast<size_t>(max_group_slots_) * kDim, 0);
    zero_low_rows_.assign(static_cast<size_t>(max_size) * kDim, 0);
  } else {
    low_panels_.assign(total_panels * kInt8PanelBytes, 0);
    low_.resize(num_centroids * kDim);
  }
  slot_norm_.assign(total_panels * kInt8PanelWidth, kPaddingNorm);
  slot_weight_.assign(total_panels * kInt8PanelWidth, 0.0f);
  norm_.resize(num_centroids);
  for (uint32_t g = 0; g < num_groups; ++g) {
    int8_t* panels = panels_.data() + static_cast<size_t>(group_panel_offsets_[g]) * kInt8PanelBytes;
    int8_t* low_panels =
        integral_ ? nullptr
                  : low_panels_.data() + static_cast<size_t>(group_panel_offsets_[g]) * kInt8PanelBytes;
    for (uint32_t i = 0; i < group_size_[g]; ++i) {
      const uint32_t index = group_first_[g] + i;
      const float* c = centroids.data() + static_cast<size_t>(index) * kDim;
      const size_t panel_offset = static_cast<size_t>(i / kInt8PanelWidth) * kInt8PanelBytes;
      int8_t* panel = panels + panel_offset;
      const uint32_t lane = i % kInt8PanelWidth;
      double norm = 0.0, error_sum = 0.0, error_square_sum = 0.0;
      for (int d = 0; d < kDim; ++d) {
        const double coarse = std::nearbyint(static_cast<double>(c[d]));       // 0..255
        const double fine = std::nearbyint(static_cast<double>(c[d]) * 128.0);  // 0..32640
        const size_t at = (d / 4) * 4 * kInt8PanelWidth + lane * 4 + d % 4;
        panel[at] = static_cast<int8_t>(static_cast<int>(coarse) - 128);
        if (!integral_) {
          const auto low =
              static_cast<int8_t>(static_cast<int>(fine) - 128 * static_cast<int>(coarse));
          low_[static_cast<size_t>(index) * kDim + d] = low;
          low_panels[panel_offset + at] = low;
        }
        norm += static_cast<double>(c[d]) * c[d];
        const double error = fine / 128.0 - coarse;
        error_sum += error;
        error_square_sum += error * error;
      }
      const double mean_error = error_sum / kDim;
      const double spread =
          std::sqrt(std::max(0.0, error_square_sum - error_sum * mean_error)) * (1.0 + 1e-9);
      group_spread_[g] = std::max(group_spread_[g], spread);
      norm_[index] = norm;
      const size_t slot = SlotBase(g) + i;
      slot_norm_[slot] = static_cast<float>(norm);
      slot_exact_norm_[slot] = norm;
      slot_weight_[slot] = static_cast<float>(2.0 * (128.0 + mean_error));
      if (integral_) slot_integral_norm_[slot] = static_cast<int32_t>(norm);  // exact: < 2^24
    }
  }
}

size_t Int8Centroids::heap_bytes() const {
  const auto bytes = [](const auto& v) { return v.size() * sizeof(v[0]); };
  return bytes(panels_) + bytes(low_panels_) + bytes(slot_exact_norm_) +
         bytes(slot_integral_norm_) + bytes(slot_norm_) + bytes(slot_weight_) +
         bytes(group_spread_) + bytes(norm_) + bytes(low_) + bytes(zero_low_panels_) +
         bytes(zero_low_rows_) + bytes(group_panel_offsets_) + bytes(group_first_) +
         bytes(group_size_);
}

void PrepareInt8Query(const uint8_t* descriptor, int16_t* widened, Int8Query* query) {
  int32_t sum = 0, square_sum = 0;  // <= 128 * 255^2 < 2^31
  for (int d = 0; d < kDim; ++d) {
    sum += descriptor[d];
    square_sum += static_cast<int32_t>(descriptor[d]) * descriptor[d];
  }
  if (widened != nullptr) {
    for (int d = 0; d < kDim; ++d) widened[d] = descriptor[d];
  }
  const double centered = static_cast<double>(square_sum) - static_cast<double>(sum) * sum / kDim;
  query->bytes = descriptor;
  query->widened = widened;
  query->sum = sum;
  query->radius = static_cast<float>(std::sqrt(std::max(0.0, centered)) * (1.0 + 1e-6));
}

namespace {

// The candidates of one query's dot row: the centroids whose first-pass score A lies within
// the bound of the k-th smallest A (they include the k smallest F; see the header), ascending,
// in candidates (room for max_group_slots() + 16); returns how many (>= k).
uint32_t BoundCandidates(const Int8Kernels& kernels, const Int8Centroids& centroids,
                         uint32_t group, const Int8Query& query, const int32_t* dots, uint32_t k,
                         uint32_t* candidates, Int8SearchScratch& s, bool fused = false) {
  const uint32_t size = centroids.group_size(group);
  const uint32_t slots = centroids.group_num_panels(group) * kInt8PanelWidth;
  float* approx = s.approx.data();
  const double margin =
      4.0 * static_cast<double>(query.radius) * centroids.group_spread(group) + kScoreSlack;
  if (fused && k == 2 && kernels.finish_row_two != nullptr) {
    // The second smallest A straight from the row: the same threshold, hence the same
    // candidates, as the widening and selection below.
    float second;
    kernels.finish_row_two(dots, centroids.group_norms(group), centroids.group_weights(group),
                           query.sum, slots, approx, &second);
    const uint32_t num_candidates = kernels.collect_below(
        approx, size, static_cast<float>(static_cast<double>(second) + margin), candidates);
    s.reranked += num_candidates;
    ++s.rows;
    s.rows_k_candidates += num_candidates == k;
    return num_candidates;
  }
  double kth = kernels.finish_row(dots, centroids.group_norms(group),
                                  centroids.group_weights(group), query.sum, slots, approx);
  uint32_t num_candidates =
      kernels.collect_below(approx, size, static_cast<float>(kth + margin), candidates);
  if (k > 1) {
    // The k-th smallest A lies among the values within some margin of the minimum: widen the
    // margin until >= k values are inside (usually at once), then select among those few.
    double window = margin;
    uint32_t n = num_candidates;
    while (n < k) {
      window *= 4.0;
      const float limit = window < 1e12 ? static_cast<float>(kth + window) : 3.0e38f;
      n = kernels.collect_below(approx, size, limit, candidates);
    }
    float* values = s.kth.data();
    float kth_value;
    if (n <= 32) {
      // Few values: sorted insertion of the k smallest.
      uint32_t filled = 0;
      for (uint32_t i = 0; i < n; ++i) {
        const float v = approx[candidates[i]];
        if (filled == k && !(v < values[k - 1])) continue;
        uint32_t pos = filled < k ? filled++ : k - 1;
        while (pos > 0 && v < values[pos - 1]) {
          values[pos] = values[pos - 1];
          --pos;
        }
        values[pos] = v;
      }
      kth_value = values[k - 1];
    } else {
      for (uint32_t i = 0; i < n; ++i) values[i] = approx[candidates[i]];
      std::nth_element(values, values + (k - 1), values + n);
      kth_value = values[k - 1];
    }
    if (kth_value > kth || n != num_candidates) {
      kth = kth_value;
      num_candidates = kernels.collect_below(approx, size, static_cast<float>(kth + margin),
                                             candidates);
    }
  }
  s.reranked += num_candidates;
  ++s.rows;
  s.rows_k_candidates += num_candidates == k;
  return num_candidates;
}

// The k best of one query's dot row (see NearestKInGroup) among its candidates, each re-ranked
// by F (one low_dot each).
void RerankCandidates(const Int8Kernels& kernels, const Int8Centroids& centroids, uint32_t group,
                      const Int8Query& query, const int32_t* dots, uint32_t k,
                      const uint32_t* candidates, uint32_t num_candidates, uint32_t* best,
                      double* best_score) {
  const uint32_t first = centroids.group_first(group);
  // x.round(c) = dot + 128 sum(x); F = |c|^2 - 2 x.round(128 c) / 128.
  const int64_t offset = 128 * static_cast<int64_t>(query.sum);
  if (k == 1) {
    // The common case (words): a branch-free minimum; strict < keeps the lower index on ties.
    double best_value = 0.0;
    uint32_t best_index = 0;
    for (uint32_t i = 0; i < num_candidates; ++i) {
      const uint32_t j = candidates[i];
      const int64_t coarse_dot = dots[j] + offset;
      const int32_t low_dot = kernels.low_dot(query.bytes, centroids.low_row(first + j));
      const double score = centroids.norm(first + j) - 2.0 * static_cast<double>(coarse_dot) -
                           static_cast<double>(low_dot) / 64.0;
      const bool better = i == 0 || score < best_value;
      best_value = better ? score : best_value;
      best_index = better ? j : best_index;
    }
    best[0] = best_index;
    best_score[0] = best_value;
    return;
  }
  uint32_t filled = 0;
  for (uint32_t i = 0; i < num_candidates; ++i) {
    const uint32_t j = candidates[i];
    const int64_t coarse_dot = dots[j] + offset;
    const int32_t low_dot = kernels.low_dot(query.bytes, centroids.low_row(first + j));
    const double score = centroids.norm(first + j) - 2.0 * static_cast<double>(coarse_dot) -
                         static_cast<double>(low_dot) / 64.0;
    InsertIntoBest(score, j, k, &filled, best, best_score);
  }
}

}  // namespace

void NearestKInGroup(const Int8Kernels& kernels, const Int8Centroids& centroids, uint32_t group,
                     const Int8Query* queries, const uint32_t* ids, size_t num_ids, uint32_t k,
                     uint32_t* best, double* best_score, Int8SearchScratch& s,
                     Int8Rerank rerank) {
  const uint32_t num_panels = centroids.group_num_panels(group);
  const uint32_t slots = num_panels * kInt8PanelWidth;
  s.dots.resize(static_cast<size_t>(kInt8TileQueries) * centroids.max_group_slots());
  s.approx.resize(centroids.max_group_slots());
  s.kth.resize(centroids.max_group_slots());
  s.candidates.resize(centroids.max_group_slots() + kInt8PanelWidth);
  const int8_t* panels = centroids.group_panels(group);
  const uint32_t first = centroids.group_first(group);
  // The re-ranking reads the low rows of a few candidates per query, at random in the group, in
  // a dependent chain; in a localizer the whole vocabulary has left the caches since the last
  // query (matching streams MBs of signatures), so each such read went to memory. The group's
  // rows (size x 128 B, ~13 KB for a 100-word cell) are requested up front instead, in one
  // sequential sweep that overlaps the first tiles' dot products.
  // The next group's panels and low rows likewise (the quantizer visits the cells in order).
  const auto prefetch = [](const int8_t* data, size_t bytes) {
    for (size_t offset = 0; offset < bytes; offset += 64) __builtin_prefetch(data + offset);
  };
  prefetch(centroids.low_row(first), static_cast<size_t>(centroids.group_size(group)) * kDim);
  if (group + 1 < centroids.num_groups()) {
    prefetch(centroids.group_panels(group + 1),
             static_cast<size_t>(centroids.group_num_panels(group + 1)) * kInt8PanelBytes);
    prefetch(centroids.low_row(centroids.group_first(group + 1)),
             static_cast<size_t>(centroids.group_size(group + 1)) * kDim);
  }
  for (size_t i = 0; i < num_ids; i += kInt8TileQueries) {
    const TileRows tile = GatherTile(queries, ids, i, num_ids);
    const int n = tile.n;
    kernels.dot_tile(tile.bytes, tile.widened, n, panels, static_cast<int>(num_panels),
                     s.dots.data(), slots);
    if (rerank == Int8Rerank::kFusedRow && k == 1 && kernels.select_row != nullptr) {
      const double spread = centroids.group_spread(group);
      for (int q = 0; q < n; ++q) {
        const Int8Query& query = queries[ids[i + q]];
        const double margin = 4.0 * static_cast<double>(query.radius) * spread + kScoreSlack;
        uint32_t count;
        best[i + q] = kernels.select_row(
            s.dots.data() + q * slots, centroids.group_norms(group), centroids.group_weights(group),
            query.sum, slots, centroids.group_size(group), margin, query.bytes,
            centroids.low_row(first), centroids.norms_from(first), s.approx.data(),
            s.candidates.data(), &count, best_score + i + q);
        s.reranked += count;
        ++s.rows;
        s.rows_k_candidates += count == 1;
      }
      continue;
    }
    for (int q = 0; q < n; ++q) {
      const Int8Query& query = queries[ids[i + q]];
      const int32_t* dots = s.dots.data() + q * slots;
      const uint32_t count = BoundCandidates(kernels, centroids, group, query, dots, k,
                                             s.candidates.data(), s,
                                             rerank == Int8Rerank::kFusedRow);
      RerankCandidates(kernels, centroids, group, query, dots, k, s.candidates.data(), count,
                       best + (i + q) * k, best_score + (i + q) * k);
    }
  }
}

namespace {

// The k smallest of scores[0..size) by (score, index), best first (k <= size).
void SmallestK(const double* scores, uint32_t size, uint32_t k, uint32_t* best,
               double* best_score, std::vector<uint32_t>& order) {
  if (k <= 8) {
    // Sorted insertion in index order; strict < keeps the lower index first on ties.
    uint32_t filled = 0;
    for (uint32_t j = 0; j < size; ++j) InsertIntoBest(scores[j], j, k, &filled, best, best_score);
    return;
  }
  order.resize(size);
  for (uint32_t j = 0; j < size; ++j) order[j] = j;
  std::partial_sort(order.begin(), order.begin() + k, order.end(), [scores](uint32_t a, uint32_t b) {
    return scores[a] < scores[b] || (scores[a] == scores[b] && a < b);
  });
  for (uint32_t i = 0; i < k; ++i) {
    best[i] = order[i];
    best_score[i] = scores[order[i]];
  }
}

}  // namespace

namespace {

// (F, slot) as one ordered integer: F * 2^32 + slot (|F| < 2^31, slot < 2^32).
inline int64_t IntegralKey(int32_t score, uint32_t slot) {
  return static_cast<int64_t>(score) * (int64_t{1} << 32) + slot;
}
inline uint32_t KeySlot(int64_t key) { return static_cast<uint32_t>(key & 0xffffffff); }
inline double KeyScore(int64_t key) {
  return static_cast<double>((key - KeySlot(key)) / (int64_t{1} << 32));
}

}  // namespace

void NearestKInGroupIntegral(const Int8Kernels& kernels, const Int8Centroids& centroids,
                             uint32_t group, const Int8Query* queries, const uint32_t* ids,
                             size_t num_ids, uint32_t k, uint32_t* best, double* best_score,
                             Int8SearchScratch& s) {
  const uint32_t num_panels = centroids.group_num_panels(group);
  const uint32_t slots = num_panels * kInt8PanelWidth;
  const uint32_t size = centroids.group_size(group);
  const int8_t* panels = centroids.group_panels(group);
  const int32_t* norms = centroids.group_integral_norms(group);
  const bool fused = k <= 2 && kernels.nearest_integral_tile != nullptr;
  s.keys.resize(fused ? static_cast<size_t>(kInt8TileQueries) * k : slots);
  if (!fused) s.dots.resize(static_cast<size_t>(kInt8TileQueries) * centroids.max_group_slots());
  if (group + 1 < centroids.num_groups()) {
    // The next cell's panels (the quantizer visits the cells in order).
    const int8_t* next = centroids.group_panels(group + 1);
    const size_t bytes = static_cast<size_t>(centroids.group_num_panels(group + 1)) * kInt8PanelBytes;
    for (size_t offset = 0; offset < bytes; offset += 64) __builtin_prefetch(next + offset);
  }
  for (size_t i = 0; i < num_ids; i += kInt8TileQueries) {
    const TileRows tile = GatherTile(queries, ids, i, num_ids);
    const int n = tile.n;
    const auto& bytes = tile.bytes;
    const auto& widened = tile.widened;
    const auto& sums = tile.sums;
    if (fused) {
      kernels.nearest_integral_tile(bytes, n, panels, static_cast<int>(num_panels), norms, sums, k,
                                    s.keys.data());
      for (size_t j = 0; j < static_cast<size_t>(n) * k; ++j) {
        best[i * k + j] = KeySlot(s.keys[j]);
        best_score[i * k + j] = KeyScore(s.keys[j]);
      }
      continue;
    }
    kernels.dot_tile(bytes, widened, n, panels, static_cast<int>(num_panels), s.dots.data(), slots);
    for (int q = 0; q < n; ++q) {
      const int32_t* dots = s.dots.data() + q * slots;
      // x.c = dot + 128 sum(x) (the panels hold c - 128).
      const int32_t offset = 256 * sums[q];
      for (uint32_t j = 0; j < size; ++j) {
        s.keys[j] = IntegralKey(norms[j] - 2 * dots[j] - offset, j);
      }
      std::partial_sort(s.keys.begin(), s.keys.begin() + k, s.keys.begin() + size);
      for (uint32_t j = 0; j < k; ++j) {
        best[(i + q) * k + j] = KeySlot(s.keys[j]);
        best_score[(i + q) * k + j] = KeyScore(s.keys[j]);
      }
    }
  }
}

void NearestKInGroupExact(const Int8Kernels& kernels, const Int8Centroids& centroids,
                          uint32_t group, const Int8Query* queries, const uint32_t* ids,
                          size_t num_ids, uint32_t k, uint32_t* best, double* best_score,
                          Int8SearchScratch& s) {
  const uint32_t num_panels = centroids.group_num_panels(group);
  const uint32_t slots = num_panels * kInt8PanelWidth;
  const uint32_t size = centroids.group_size(group);
  const int8_t* panels = centroids.group_panels(group);
  const int8_t* low_panels = centroids.group_low_panels(group);
  const double* norms = centroids.group_exact_norms(group);
  const bool fused = k == 1 && kernels.nearest_exact_tile != nullptr;
  if (!fused) {
    s.dots.resize(static_cast<size_t>(kInt8TileQueries) * centroids.max_group_slots());
    s.low_dots.resize(s.dots.size());
    s.scores.resize(centroids.max_group_slots());
  }
  for (size_t i = 0; i < num_ids; i += kInt8TileQueries) {
    const TileRows tile = GatherTile(queries, ids, i, num_ids);
    const int n = tile.n;
    const auto& bytes = tile.bytes;
    const auto& widened = tile.widened;
    const auto& sums = tile.sums;
    if (fused) {
      kernels.nearest_exact_tile(bytes, n, panels, low_panels, static_cast<int>(num_panels), norms,
                                 sums, best + i, best_score + i);
      continue;
    }
    kernels.dot_tile(bytes, widened, n, panels, static_cast<int>(num_panels), s.dots.data(), slots);
    kernels.dot_tile(bytes, widened, n, low_panels, static_cast<int>(num_panels),
                     s.low_dots.data(), slots);
    for (int q = 0; q < n; ++q) {
      const int32_t* dots = s.dots.data() + q * slots;
      const int32_t* low_dots = s.low_dots.data() + q * slots;
      uint32_t* out = best + (i + q) * k;
      double* out_score = best_score + (i + q) * k;
      if (k == 1) {
        out[0] = kernels.finish_exact(dots, low_dots, norms, sums[q], slots, nullptr, out_score);
        continue;
      }
      kernels.finish_exact(dots, low_dots, norms, sums[q], slots, s.scores.data(), out_score);
      SmallestK(s.scores.data(), size, k, out, out_score, s.candidates);
    }
  }
}

}  // namespace cpfloc::index_internal
