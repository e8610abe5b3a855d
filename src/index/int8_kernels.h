// Integer dot-product kernels for the quantizer's first pass: uint8 descriptors against centroids
// rounded to integers and stored as int8 (value - 128) in panels of 16 centroids, 4 dimensions
// interleaved (the AVX-512 VNNI `vpdpbusd` layout). Integer sums are exact, so the AVX-512, AVX2
// and portable versions return identical dots and the quantizer's words cannot depend on the CPU.
#pragma once

#include <cstddef>
#include <cstdint>

#include "index/distance_kernels.h"

namespace cpfloc::index_internal {

// Centroids per int8 panel: one 512-bit register of int32 lanes.
inline constexpr int kInt8PanelWidth = 16;
// Bytes of one panel: for dimension quad k (dims 4k..4k+3), 16 centroids x 4 bytes.
inline constexpr int kInt8PanelBytes = kDim * kInt8PanelWidth;
// Query rows per call of DotTileFn.
inline constexpr int kInt8TileQueries = 4;

// For q < num_queries (1..kInt8TileQueries) and slot s < num_panels * 16:
//   dots[q * dot_stride + s] = sum_d queries[q][d] * centroid_s[d]   (centroid_s as int8)
// `queries16` holds the same rows widened to int16 (the AVX2 version reads those).
using DotTileFn = void (*)(const uint8_t* const* queries, const int16_t* const* queries16,
                           int num_queries, const int8_t* panels, int num_panels, int32_t* dots,
                           size_t dot_stride);

// approx[s] = norms[s] - (2 dots[s] + sum * weights[s]) for s < slots (a multiple of 16);
// returns the smallest approx.
using FinishRowFn = float (*)(const int32_t* dots, const float* norms, const float* weights,
                              int32_t sum, uint32_t slots, float* approx);
// The same approx; returns the smallest and writes the second smallest (counting equal values
// twice) to *second (slots >= 2).
using FinishRowTwoFn = float (*)(const int32_t* dots, const float* norms, const float* weights,
                                 int32_t sum, uint32_t slots, float* approx, float* second);

// Writes the indices s < count with values[s] <= threshold to out, ascending; returns how many.
// `out` must hold count + 16 entries (vector versions store whole registers).
using CollectBelowFn = uint32_t (*)(const float* values, uint32_t count, float threshold,
                                    uint32_t* out);

// sum_d x[d] * low[d] over 128 dims (low: int8).
using LowDotFn = int32_t (*)(const uint8_t* x, const int8_t* low);

// The exact search (int8_centroids.h): for s < slots, with dots / low_dots from dot_tile over a
// group's panels / low panels,
//   F[s] = norms[s] - 2 (dots[s] + 128 sum) - low_dots[s] / 64   (double, left to right)
// the re-ranking's score; writes F to scores when non-null, the smallest F to *best_score and
// returns its slot (the lowest on ties).
using FinishExactFn = uint32_t (*)(const int32_t* dots, const int32_t* low_dots,
                                   const double* norms, int32_t sum, uint32_t slots,
                                   double* scores, double* best_score);

// The same fused into the tile: for q < num_queries, the slot of the smallest F of query q
// against num_panels panels and low panels (best[q], best_score[q]); sums[q] = sum(queries[q]).
using NearestExactTileFn = void (*)(const uint8_t* const* queries, int num_queries,
                                    const int8_t* panels, const int8_t* low_panels,
                                    int num_panels, const double* norms, const int32_t* sums,
                                    uint32_t* best, double* best_score);

// The words' row selection (k = 1) in one call, the same result as finish_row, collect_below
// and a low_dot per candidate (int8_centroids.cc, BoundCandidates + RerankCandidates): A into
// approx, the candidates A <= float(min A + margin) into candidates (room for slots + 16, their
// count to *num_candidates), each re-ranked by F = exact_norms[j] - 2 (dots[j] + 128 sum) -
// x.low_rows[j] / 64 (strict <: the lowest index on ties); returns the best index, its F in
// *best_score.
using SelectRowFn = uint32_t (*)(const int32_t* dots, const float* norms, const float* weights,
                                 int32_t sum, uint32_t slots, uint32_t size, double margin,
                                 const uint8_t* x, const int8_t* low_rows,
                                 const double* exact_norms, float* approx, uint32_t* candidates,
                                 uint32_t* num_candidates, double* best_score);

// The integral search (centroids that are all integers, int8_centroids.h): for q < num_queries,
// the k (1 or 2) smallest keys of query q against num_panels panels, best first, in
// keys[q * k ..]: key = F * 2^32 + slot with the exact integer score
//   F[s] = norms[s] - 2 dots[s] - 256 sums[q]   (= |c|^2 - 2 x.c; int32 throughout)
// so the smallest key is the smallest F, the lowest slot on ties.
using NearestIntegralTileFn = void (*)(const uint8_t* const* queries, int num_queries,
                                       const int8_t* panels, int num_panels, const int32_t* norms,
                                       const int32_t* sums, uint32_t k, int64_t* keys);

struct Int8Kernels {
  DotTileFn dot_tile;
  FinishRowFn finish_row;
  CollectBelowFn collect_below;
  LowDotFn low_dot;
  FinishExactFn finish_exact;
  NearestExactTileFn nearest_exact_tile;  // null: dot_tile twice + finish_exact
  SelectRowFn select_row;                 // null: the separate calls
  FinishRowTwoFn finish_row_two;          // null: the k-th smallest A found by selection
  NearestIntegralTileFn nearest_integral_tile;  // null: dot_tile + the selection in C++
  const char* name;  // "int8-portable", "int8-avx2", "int8-avx512vnni"
  bool simd;
  bool reads_queries16;  // dot_tile reads the widened rows (else they may be left unset)
};

bool CpuHasAvx512Vnni();  // avx512f + avx512bw + avx512vnni
const Int8Kernels& PortableInt8Kernels();
// Null when the CPU lacks the instructions.
const Int8Kernels* Avx2Int8Kernels();
const Int8Kernels* Avx512VnniInt8Kernels();

}  // namespace cpfloc::index_internal
