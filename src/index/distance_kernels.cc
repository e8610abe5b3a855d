#include "index/distance_kernels.h"

#include <immintrin.h>

namespace cpfloc::index_internal {
namespace {

// ---- Portable: the same arithmetic order per (query, centroid) as the AVX2 kernel up to FMA
// contraction, so the two agree to float rounding.
void ScoreTilePortable(const float* const* queries, int num_queries, const float* panels,
                       int num_panels, const float* offsets, float scale, float* scores,
                       size_t score_stride) {
  for (int q = 0; q < num_queries; ++q) {
    const float* x = queries[q];
    for (int p = 0; p < num_panels; ++p) {
      const float* panel = panels + static_cast<size_t>(p) * kPanelFloats;
      float acc[kPanelWidth] = {};
      for (int d = 0; d < kDim; ++d) {
        const float xd = x[d];
        const float* column = panel + d * kPanelWidth;
        for (int j = 0; j < kPanelWidth; ++j) acc[j] += xd * column[j];
      }
      float* out = scores + q * score_stride + p * kPanelWidth;
      for (int j = 0; j < kPanelWidth; ++j) {
        const float offset = offsets != nullptr ? offsets[p * kPanelWidth + j] : 0.0f;
        out[j] = offset + scale * acc[j];
      }
    }
  }
}

uint32_t ArgMinPortable(const float* values, uint32_t count) {
  uint32_t best = 0;
  for (uint32_t i = 1; i < count; ++i) {
    if (values[i] < values[best]) best = i;
  }
  return best;
}

void PackGreaterPortable(const float* values, const float* thresholds, uint32_t bits,
                         uint64_t* out) {
  for (uint32_t w = 0; w < bits / 64; ++w) {
    uint64_t word = 0;
    for (uint32_t b = 0; b < 64; ++b) {
      const uint32_t i = w * 64 + b;
      word |= static_cast<uint64_t>(values[i] > thresholds[i]) << b;
    }
    out[w] = word;
  }
}

// ---- AVX2 / FMA.
template <int NQ, int NP>
__attribute__((target("avx2,fma"))) inline void TileAvx2(const float* const* queries,
                                                          const float* panels,
                                                          const float* offsets, float scale,
                                                          float* scores, size_t score_stride,
                                                          int panel_index) {
  __m256 acc[NQ][NP];
  for (int q = 0; q < NQ; ++q) {
    for (int p = 0; p < NP; ++p) acc[q][p] = _mm256_setzero_ps();
  }
  const float* panel0 = panels + static_cast<size_t>(panel_index) * kPanelFloats;
  for (int d = 0; d < kDim; ++d) {
    __m256 column[NP];
    for (int p = 0; p < NP; ++p) {
      column[p] = _mm256_loadu_ps(panel0 + p * kPanelFloats + d * kPanelWidth);
    }
    for (int q = 0; q < NQ; ++q) {
      const __m256 xd = _mm256_broadcast_ss(queries[q] + d);
      for (int p = 0; p < NP; ++p) acc[q][p] = _mm256_fmadd_ps(xd, column[p], acc[q][p]);
    }
  }
  const __m256 scale_v = _mm256_set1_ps(scale);
  for (int p = 0; p < NP; ++p) {
    const int slot = (panel_index + p) * kPanelWidth;
    const __m256 offset =
        offsets != nullptr ? _mm256_loadu_ps(offsets + slot) : _mm256_setzero_ps();
    for (int q = 0; q < NQ; ++q) {
      _mm256_storeu_ps(scores + q * score_stride + slot,
                       _mm256_fmadd_ps(scale_v, acc[q][p], offset));
    }
  }
}

template <int NQ>
__attribute__((target("avx2,fma"))) void ScoreTileAvx2Rows(const float* const* queries,
                                                           const float* panels, int num_panels,
                                                           const float* offsets, float scale,
                                                           float* scores, size_t score_stride) {
  int p = 0;
  for (; p + 2 <= num_panels; p += 2) {
    TileAvx2<NQ, 2>(queries, panels, offsets, scale, scores, score_stride, p);
  }
  if (p < num_panels) TileAvx2<NQ, 1>(queries, panels, offsets, scale, scores, score_stride, p);
}

__attribute__((target("avx2,fma"))) void ScoreTileAvx2(const float* const* queries,
                                                       int num_queries, const float* panels,
                                                       int num_panels, const float* offsets,
                                                       float scale, float* scores,
                                                       size_t score_stride) {
  switch (num_queries) {
    case 1: ScoreTileAvx2Rows<1>(queries, panels, num_panels, offsets, scale, scores, score_stride); break;
    case 2: ScoreTileAvx2Rows<2>(queries, panels, num_panels, offsets, scale, scores, score_stride); break;
    case 3: ScoreTileAvx2Rows<3>(queries, panels, num_panels, offsets, scale, scores, score_stride); break;
    default: ScoreTileAvx2Rows<4>(queries, panels, num_panels, offsets, scale, scores, score_stride); break;
  }
}

__attribute__((target("avx2,fma"))) uint32_t ArgMinAvx2(const float* values, uint32_t count) {
  if (count < 16) return ArgMinPortable(values, count);
  // Lane-wise minimum with its index; strict < keeps the first index per lane, and the final
  // reduction breaks ties by the smaller index, so the result equals the portable scan.
  __m256 best = _mm256_loadu_ps(values);
  __m256i best_index = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
  __m256i index = best_index;
  const __m256i step = _mm256_set1_epi32(8);
  uint32_t i = 8;
  for (; i + 8 <= count; i += 8) {
    index = _mm256_add_epi32(index, step);
    const __m256 v = _mm256_loadu_ps(values + i);
    const __m256 less = _mm256_cmp_ps(v, best, _CMP_LT_OQ);
    best = _mm256_blendv_ps(best, v, less);
    best_index = _mm256_castps_si256(_mm256_blendv_ps(_mm256_castsi256_ps(best_index),
                                                      _mm256_castsi256_ps(index), less));
  }
  alignas(32) float lane_value[8];
  alignas(32) uint32_t lane_index[8];
  _mm256_store_ps(lane_value, best);
  _mm256_store_si256(reinterpret_cast<__m256i*>(lane_index), best_index);
  uint32_t result = lane_index[0];
  float result_value = lane_value[0];
  for (int j = 1; j < 8; ++j) {
    if (lane_value[j] < result_value ||
        (lane_value[j] == result_value && lane_index[j] < result)) {
      result_value = lane_value[j];
      result = lane_index[j];
    }
  }
  for (; i < count; ++i) {
    if (values[i] < result_value) {
      result_value = values[i];
      result = i;
    }
  }
  return result;
}

__attribute__((target("avx2,fma"))) void PackGreaterAvx2(const float* values,
                                                         const float* thresholds, uint32_t bits,
                                                         uint64_t* out) {
  for (uint32_t w = 0; w < bits / 64; ++w) {
    uint64_t word = 0;
    for (uint32_t b = 0; b < 64; b += 8) {
      const uint32_t i = w * 64 + b;
      const __m256 greater = _mm256_cmp_ps(_mm256_loadu_ps(values + i),
                                           _mm256_loadu_ps(thresholds + i), _CMP_GT_OQ);
      word |= static_cast<uint64_t>(static_cast<uint32_t>(_mm256_movemask_ps(greater))) << b;
    }
    out[w] = word;
  }
}

}  // namespace

bool CpuHasAvx2Fma() {
  static const bool has = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
  return has;
}

const Kernels& PortableKernels() {
  static const Kernels kernels{&ScoreTilePortable, &ArgMinPortable, &PackGreaterPortable, false};
  return kernels;
}

const Kernels* Avx2Kernels() {
  static const Kernels kernels{&ScoreTileAvx2, &ArgMinAvx2, &PackGreaterAvx2, true};
  return CpuHasAvx2Fma() ? &kernels : nullptr;
}

const Kernels& SelectKernels(bool allow_simd) {
  const Kernels* avx2 = Avx2Kernels();
  return allow_simd && avx2 != nullptr ? *avx2 : PortableKernels();
}

}  // namespace cpfloc::index_internal
