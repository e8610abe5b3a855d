// Dense kernels behind the vocabulary and the Hamming embedding: dot products of float query rows
// against centroids stored transposed in panels of 8, and an arg-min over a score row. Each has an
// AVX2/FMA version chosen at run time (the build's -march is x86-64-v2) and a portable fallback.
#pragma once

#include <cstddef>
#include <cstdint>

namespace cpfloc::index_internal {

inline constexpr int kDim = 128;
// Centroids per panel: one AVX2 register of floats.
inline constexpr int kPanelWidth = 8;
// Floats in one panel: for dim d, the 8 centroids' component d are contiguous.
inline constexpr int kPanelFloats = kDim * kPanelWidth;
// Query rows scored together: the register tile is kMaxTileQueries x 2 panels.
inline constexpr int kMaxTileQueries = 4;

// For q < num_queries (1..kMaxTileQueries) and slot s < num_panels * 8:
//   scores[q * score_stride + s] = offsets[s] + scale * dot(queries[q], centroid s)
// `offsets` may be null (treated as 0). Distances use offsets = |c|^2 and scale = -2, so the score
// plus |x|^2 is the squared L2 distance; projections use offsets = null and scale = 1.
using ScoreTileFn = void (*)(const float* const* queries, int num_queries, const float* panels,
                             int num_panels, const float* offsets, float scale, float* scores,
                             size_t score_stride);

// Index of the smallest of values[0..count) (the first one on ties); count >= 1.
using ArgMinFn = uint32_t (*)(const float* values, uint32_t count);

// Bit i of out (word i / 64, bit i % 64) = values[i] > thresholds[i], for i < bits (bits % 64 == 0).
using PackGreaterFn = void (*)(const float* values, const float* thresholds, uint32_t bits,
                               uint64_t* out);

struct Kernels {
  ScoreTileFn score_tile;
  ArgMinFn arg_min;
  PackGreaterFn pack_greater;
  bool simd;  // true for the AVX2/FMA versions
};

bool CpuHasAvx2Fma();
// The AVX2/FMA kernels when the CPU has them and `allow_simd`, else the portable ones.
const Kernels& SelectKernels(bool allow_simd = true);
const Kernels& PortableKernels();
// Null when the CPU lacks AVX2/FMA.
const Kernels* Avx2Kernels();

}  // namespace cpfloc::index_internal
