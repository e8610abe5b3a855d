// Centroids for the quantizer's integer search: each group (all coarse centroids, or one coarse
// cell's words) as int8 panels of round(c) - 128 for the first pass, plus a row of
// low = round(128 c) - 128 round(c) (in [-64, 64]) per centroid to re-rank the first pass's
// candidates: x.round(128 c) = 128 x.round(c) + x.low, with x.round(c) from the first pass.
//
// Why the result is still the nearest word: with e = round(128 c) / 128 - round(c), the first
// pass's score A(c) = |c|^2 - 2 x.round(c) - 2 sum(x) mean(e) differs from the re-ranking score
// F(c) = |c|^2 - 2 x.round(128 c) / 128 by 2 (x - mean(x)).(e - mean(e)), at most
// 2 |x - mean(x)| |e - mean(e)| (Cauchy-Schwarz). Every centroid whose A lies within twice that
// bound of the k-th smallest A is re-ranked by F, so the k smallest F are found exactly; F itself
// is |c|^2 - 2 x.c up to 2 |x| |c - round(128 c)/128| (about 1 for RootSIFT; float rounding in
// the float kernel is of the same order).
//
// The integral search (NearestKInGroupIntegral): when every component of every centroid is an
// integer (a vocabulary trained with integer centroids), low = 0 and A, F and |c|^2 - 2 x.c are
// one integer, |c|^2 - 2 (dot + 128 sum(x)), exact in int32 (|F| <= 128 * 255^2 < 2^24). One int8
// pass then decides everything: no bound, no re-ranking, no second pass, and the same k smallest
// F (ties: the lower index) as the other searches.
//
// The exact search (NearestKInGroupExact) needs no bound: the low values are also stored as
// panels, a second int8 pass gives x.low for every centroid, and F is evaluated for all of them
// with the same double arithmetic as the re-ranking, so both searches return the k smallest F
// (ties: the lower index) and agree wherever the bound above holds, i.e. always.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "index/int8_kernels.h"

namespace cpfloc::index_internal {

// Norm of padding slots in the exact search: F there is about 1e300, above every real F
// (|F| < 2^25), and finite.
inline constexpr double kExactPaddingNorm = 1e300;

class Int8Centroids {
 public:
  Int8Centroids() = default;
  // Same grouping contract as CentroidPanels. Every component must satisfy
  // CentroidsFitInt8 (checked by callers).
  Int8Centroids(std::span<const float> centroids, std::span<const uint32_t> group_offsets);

  // True when all components are finite and in [0, 255] (every mean of uint8 descriptors is).
  static bool CentroidsFitInt8(std::span<const float> centroids);

  // Every component of every centroid is an integer: the integral search applies.
  bool integral() const { return integral_; }

  uint32_t num_groups() const { return static_cast<uint32_t>(group_first_.size()); }
  uint32_t group_first(uint32_t g) const { return group_first_[g]; }
  uint32_t group_size(uint32_t g) const { return group_size_[g]; }
  uint32_t group_num_panels(uint32_t g) const {
    return group_panel_offsets_[g + 1] - group_panel_offsets_[g];
  }
  uint32_t max_group_slots() const { return max_group_slots_; }
  const int8_t* group_panels(uint32_t g) const {
    return panels_.data() + static_cast<size_t>(group_panel_offsets_[g]) * kInt8PanelBytes;
  }
  // The low values of group g in the same panel layout (padding slots 0). Integral centroids
  // have none: every group shares one block of zeros (the other searches still run on them).
  const int8_t* group_low_panels(uint32_t g) const {
    if (integral_) return zero_low_panels_.data();
    return low_panels_.data() + static_cast<size_t>(group_panel_offsets_[g]) * kInt8PanelBytes;
  }
  // |c|^2 in double per slot of group g (padding slots: kExactPaddingNorm).
  const double* group_exact_norms(uint32_t g) const { return slot_exact_norm_.data() + SlotBase(g); }
  // Per slot of group g (padding slots: norm 1e30, weight 0).
  const float* group_norms(uint32_t g) const { return slot_norm_.data() + SlotBase(g); }
  const float* group_weights(uint32_t g) const { return slot_weight_.data() + SlotBase(g); }
  // |c|^2 as an integer per slot of group g, for integral centroids (padding slots:
  // kIntegralPaddingNorm; unset when !integral()).
  const int32_t* group_integral_norms(uint32_t g) const {
    return slot_integral_norm_.data() + SlotBase(g);
  }
  // max over the group's centroids of |e - mean(e)|, rounded up.
  double group_spread(uint32_t g) const { return group_spread_[g]; }
  // Per centroid (index within the whole set).
  double norm(uint32_t c) const { return norm_[c]; }
  const double* norms_from(uint32_t c) const { return norm_.data() + c; }
  // Rows of a group are consecutive from low_row(group_first(g)) (integral: one block of zeros
  // as long as the largest group).
  const int8_t* low_row(uint32_t c) const {
    return integral_ ? zero_low_rows_.data() : low_.data() + static_cast<size_t>(c) * kDim;
  }
  // Bytes this object holds (the quantizer's copy of a centroid set).
  size_t heap_bytes() const;

 private:
  size_t SlotBase(uint32_t g) const {
    return static_cast<size_t>(group_panel_offsets_[g]) * kInt8PanelWidth;
  }

  std::vector<int8_t> panels_;
  std::vector<int8_t> low_panels_;
  std::vector<double> slot_exact_norm_;
  std::vector<int32_t> slot_integral_norm_;
  std::vector<float> slot_norm_;    // |c|^2
  std::vector<float> slot_weight_;  // 2 (128 + mean(e)): folds the -128 offset and mean(e) in
  std::vector<double> group_spread_;
  std::vector<double> norm_;
  std::vector<int8_t> low_;
  std::vector<int8_t> zero_low_panels_;  // integral: max group panels x kInt8PanelBytes zeros
  std::vector<int8_t> zero_low_rows_;    // integral: max group size x 128 zeros
  std::vector<uint32_t> group_panel_offsets_;
  std::vector<uint32_t> group_first_;
  std::vector<uint32_t> group_size_;
  uint32_t max_group_slots_ = 0;
  bool integral_ = false;
};

// Norm of padding slots in the integral search: F there is above every real F (< 2^25) and
// F * 2^32 + slot stays inside int64.
inline constexpr int32_t kIntegralPaddingNorm = 1 << 30;

// One descriptor prepared for the integer search.
struct Int8Query {
  const uint8_t* bytes;
  const int16_t* widened;  // the 128 values as int16
  int32_t sum;             // sum(x)
  float radius;            // |x - mean(x)|, rounded up
};

// Fills `query`; `widened` (128 int16) may be null when the kernel does not read it.
void PrepareInt8Query(const uint8_t* descriptor, int16_t* widened, Int8Query* query);

// Reusable buffers of the integer search.
struct Int8SearchScratch {
  std::vector<int32_t> dots;     // kInt8TileQueries x max slots
  std::vector<int32_t> low_dots;  // the same for the low panels (exact search)
  std::vector<double> scores;     // one row of F (exact search, k > 1)
  std::vector<float> approx;     // one row
  std::vector<float> kth;        // one row (selection copy for large k)
  std::vector<uint32_t> candidates;  // per query of a tile
  std::vector<double> candidate_scores;
  std::vector<int64_t> keys;  // integral search: (F, slot) keys of a tile's queries
  uint64_t reranked = 0;  // candidates scored by F so far (statistics for the benchmark)
  uint64_t rows = 0;                // rows searched by the re-ranking search (statistics)
  uint64_t rows_k_candidates = 0;   // of those, rows with exactly k candidates (the bound alone
                                    // decided them: nothing to re-rank)
};

// How NearestKInGroup selects from a row (the same result either way): finish_row,
// collect_below and one low_dot call per candidate (the search before issue 16's quantization
// work), or, where the kernels have them, one select_row call doing all of it inline (k = 1)
// and the k-th smallest A straight from finish_row_two (k = 2).
enum class Int8Rerank { kSeparateCalls, kFusedRow };

// For each listed query (queries[ids[i]]), the `k` centroids of group g with the smallest F,
// best first (ties: lower index), written to best[i * k ..] (indices within the group) and
// best_score[i * k ..] (their F). k <= group_size(g).
void NearestKInGroup(const Int8Kernels& kernels, const Int8Centroids& centroids, uint32_t group,
                     const Int8Query* queries, const uint32_t* ids, size_t num_ids, uint32_t k,
                     uint32_t* best, double* best_score, Int8SearchScratch& scratch,
                     Int8Rerank rerank = Int8Rerank::kFusedRow);

// The same result for integral centroids (centroids.integral()) from one int8 pass:
// kernels.nearest_integral_tile where it exists and k <= 2, else dot_tile and the selection here.
void NearestKInGroupIntegral(const Int8Kernels& kernels, const Int8Centroids& centroids,
                             uint32_t group, const Int8Query* queries, const uint32_t* ids,
                             size_t num_ids, uint32_t k, uint32_t* best, double* best_score,
                             Int8SearchScratch& scratch);

// The same result from F evaluated for every centroid of the group (no bound, no candidates):
// kernels.nearest_exact_tile (the selection fused into the tile) where it exists and k == 1,
// else dot_tile over both panel sets and kernels.finish_exact per row.
void NearestKInGroupExact(const Int8Kernels& kernels, const Int8Centroids& centroids,
                          uint32_t group, const Int8Query* queries, const uint32_t* ids,
                          size_t num_ids, uint32_t k, uint32_t* best, double* best_score,
                          Int8SearchScratch& scratch);

}  // namespace cpfloc::index_internal
