#include "index/int8_kernels.h"

#include <immintrin.h>

#include <algorithm>
#include <cstring>
#include <limits>

namespace cpfloc::index_internal {
namespace {

constexpr int kQuads = kDim / 4;

void DotTilePortable(const uint8_t* const* queries, const int16_t* const* /*queries16*/,
                     int num_queries, const int8_t* panels, int num_panels, int32_t* dots,
                     size_t dot_stride) {
  for (int q = 0; q < num_queries; ++q) {
    const uint8_t* x = queries[q];
    for (int p = 0; p < num_panels; ++p) {
      const int8_t* panel = panels + static_cast<size_t>(p) * kInt8PanelBytes;
      int32_t acc[kInt8PanelWidth] = {};
      for (int k = 0; k < kQuads; ++k) {
        const int8_t* column = panel + k * 4 * kInt8PanelWidth;
        for (int j = 0; j < kInt8PanelWidth; ++j) {
          int32_t sum = 0;
          for (int t = 0; t < 4; ++t) sum += static_cast<int32_t>(x[4 * k + t]) * column[4 * j + t];
          acc[j] += sum;
        }
      }
      std::memcpy(dots + q * dot_stride + p * kInt8PanelWidth, acc, sizeof(acc));
    }
  }
}

// ---- AVX-512 VNNI: vpdpbusd multiplies 4 unsigned descriptor bytes by 4 signed centroid bytes
// and adds the sum to each int32 lane; a tile is NQ queries x NP panels of accumulators.
template <int NQ, int NP>
__attribute__((target("avx512f,avx512bw,avx512vnni"))) inline void AccumulateTileVnni(
    const uint8_t* const* queries, const int8_t* panels, int panel_index, __m512i (&acc)[NQ][NP]) {
  for (int q = 0; q < NQ; ++q) {
    for (int p = 0; p < NP; ++p) acc[q][p] = _mm512_setzero_si512();
  }
  const int8_t* panel0 = panels + static_cast<size_t>(panel_index) * kInt8PanelBytes;
  for (int k = 0; k < kQuads; ++k) {
    __m512i column[NP];
    for (int p = 0; p < NP; ++p) {
      column[p] = _mm512_loadu_si512(panel0 + p * kInt8PanelBytes + k * 4 * kInt8PanelWidth);
    }
    for (int q = 0; q < NQ; ++q) {
      int32_t quad;
      std::memcpy(&quad, queries[q] + 4 * k, 4);
      const __m512i xq = _mm512_set1_epi32(quad);
      for (int p = 0; p < NP; ++p) acc[q][p] = _mm512_dpbusd_epi32(acc[q][p], xq, column[p]);
    }
  }
}

template <int NQ, int NP>
__attribute__((target("avx512f,avx512bw,avx512vnni"))) inline void TileVnni(
    const uint8_t* const* queries, const int8_t* panels, int32_t* dots, size_t dot_stride,
    int panel_index) {
  __m512i acc[NQ][NP];
  AccumulateTileVnni<NQ, NP>(queries, panels, panel_index, acc);
  for (int q = 0; q < NQ; ++q) {
    for (int p = 0; p < NP; ++p) {
      _mm512_storeu_si512(dots + q * dot_stride + (panel_index + p) * kInt8PanelWidth, acc[q][p]);
    }
  }
}

template <int NQ>
__attribute__((target("avx512f,avx512bw,avx512vnni"))) void DotTileVnniRows(
    const uint8_t* const* queries, const int8_t* panels, int num_panels, int32_t* dots,
    size_t dot_stride) {
  // Up to 4 panels per tile: 16 accumulators + 4 columns fit the 32 zmm registers.
  int p = 0;
  for (; p + 4 <= num_panels; p += 4) TileVnni<NQ, 4>(queries, panels, dots, dot_stride, p);
  switch (num_panels - p) {
    case 3: TileVnni<NQ, 3>(queries, panels, dots, dot_stride, p); break;
    case 2: TileVnni<NQ, 2>(queries, panels, dots, dot_stride, p); break;
    case 1: TileVnni<NQ, 1>(queries, panels, dots, dot_stride, p); break;
    default: break;
  }
}

__attribute__((target("avx512f,avx512bw,avx512vnni"))) void DotTileVnni(
    const uint8_t* const* queries, const int16_t* const* /*queries16*/, int num_queries,
    const int8_t* panels, int num_panels, int32_t* dots, size_t dot_stride) {
  switch (num_queries) {
    case 1: DotTileVnniRows<1>(queries, panels, num_panels, dots, dot_stride); break;
    case 2: DotTileVnniRows<2>(queries, panels, num_panels, dots, dot_stride); break;
    case 3: DotTileVnniRows<3>(queries, panels, num_panels, dots, dot_stride); break;
    default: DotTileVnniRows<4>(queries, panels, num_panels, dots, dot_stride); break;
  }
}

// ---- AVX2: no byte dot product without VNNI (vpmaddubsw saturates at 16 bits), so 4 centroids
// x 4 dims are sign-extended to int16 and vpmaddwd'ed with the query's 4 dims broadcast; lanes
// hold (centroid, dim pair) partial sums, paired up once at the end. Half a panel (8 centroids)
// per step keeps NQ x 2 accumulators in the 16 ymm registers.
template <int NQ>
__attribute__((target("avx2"))) inline void HalfPanelAvx2(const int16_t* const* queries16,
                                                         const int8_t* panel, int half,
                                                         int32_t* dots, size_t dot_stride,
                                                         int slot) {
  __m256i acc[NQ][2];
  for (int q = 0; q < NQ; ++q) acc[q][0] = acc[q][1] = _mm256_setzero_si256();
  for (int k = 0; k < kQuads; ++k) {
    const int8_t* column = panel + k * 4 * kInt8PanelWidth + half * 32;
    const __m256i c0 = _mm256_cvtepi8_epi16(
        _mm_loadu_si128(reinterpret_cast<const __m128i*>(column)));
    const __m256i c1 = _mm256_cvtepi8_epi16(
        _mm_loadu_si128(reinterpret_cast<const __m128i*>(column + 16)));
    for (int q = 0; q < NQ; ++q) {
      int64_t quad;
      std::memcpy(&quad, queries16[q] + 4 * k, 8);
      const __m256i xq = _mm256_set1_epi64x(quad);
      acc[q][0] = _mm256_add_epi32(acc[q][0], _mm256_madd_epi16(xq, c0));
      acc[q][1] = _mm256_add_epi32(acc[q][1], _mm256_madd_epi16(xq, c1));
    }
  }
  for (int q = 0; q < NQ; ++q) {
    // hadd gives centroids (0 1 4 5 | 2 3 6 7); the 64-bit permute restores 0..7.
    const __m256i pairs = _mm256_hadd_epi32(acc[q][0], acc[q][1]);
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(dots + q * dot_stride + slot),
                        _mm256_permute4x64_epi64(pairs, 0xD8));
  }
}

template <int NQ>
__attribute__((target("avx2"))) void DotTileAvx2Rows(const int16_t* const* queries16,
                                                    const int8_t* panels, int num_panels,
                                                    int32_t* dots, size_t dot_stride) {
  for (int p = 0; p < num_panels; ++p) {
    const int8_t* panel = panels + static_cast<size_t>(p) * kInt8PanelBytes;
    HalfPanelAvx2<NQ>(queries16, panel, 0, dots, dot_stride, p * kInt8PanelWidth);
    HalfPanelAvx2<NQ>(queries16, panel, 1, dots, dot_stride, p * kInt8PanelWidth + 8);
  }
}

__attribute__((target("avx2"))) void DotTileAvx2(const uint8_t* const* /*queries*/,
                                                 const int16_t* const* queries16,
                                                 int num_queries, const int8_t* panels,
                                                 int num_panels, int32_t* dots,
                                                 size_t dot_stride) {
  switch (num_queries) {
    case 1: DotTileAvx2Rows<1>(queries16, panels, num_panels, dots, dot_stride); break;
    case 2: DotTileAvx2Rows<2>(queries16, panels, num_panels, dots, dot_stride); break;
    case 3: DotTileAvx2Rows<3>(queries16, panels, num_panels, dots, dot_stride); break;
    default: DotTileAvx2Rows<4>(queries16, panels, num_panels, dots, dot_stride); break;
  }
}

// ---- Row finishing, candidate collection and the re-ranking dot.
float FinishRowPortable(const int32_t* dots, const float* norms, const float* weights,
                        int32_t sum, uint32_t slots, float* approx) {
  const float sum_f = static_cast<float>(sum);
  float minimum = approx[0] = norms[0] - (2.0f * static_cast<float>(dots[0]) + sum_f * weights[0]);
  for (uint32_t s = 1; s < slots; ++s) {
    approx[s] = norms[s] - (2.0f * static_cast<float>(dots[s]) + sum_f * weights[s]);
    minimum = approx[s] < minimum ? approx[s] : minimum;
  }
  return minimum;
}

uint32_t CollectBelowPortable(const float* values, uint32_t count, float threshold,
                              uint32_t* out) {
  uint32_t n = 0;
  for (uint32_t s = 0; s < count; ++s) {
    out[n] = s;
    n += values[s] <= threshold ? 1 : 0;
  }
  return n;
}

int32_t LowDotPortable(const uint8_t* x, const int8_t* low) {
  int32_t sum = 0;
  for (int d = 0; d < kDim; ++d) sum += static_cast<int32_t>(x[d]) * low[d];
  return sum;
}

uint32_t FinishExactPortable(const int32_t* dots, const int32_t* low_dots, const double* norms,
                             int32_t sum, uint32_t slots, double* scores, double* best_score) {
  const double offset = 128.0 * sum;
  double best_value = 0.0;
  uint32_t best_index = 0;
  for (uint32_t s = 0; s < slots; ++s) {
    const double coarse_dot = static_cast<double>(dots[s]) + offset;
    const double score = norms[s] - 2.0 * coarse_dot - static_cast<double>(low_dots[s]) / 64.0;
    if (scores != nullptr) scores[s] = score;
    if (s == 0 || score < best_value) {
      best_value = score;
      best_index = s;
    }
  }
  *best_score = best_value;
  return best_index;
}

__attribute__((target("avx2,fma"))) float FinishRowAvx2(const int32_t* dots, const float* norms,
                                                        const float* weights, int32_t sum,
                                                        uint32_t slots, float* approx) {
  const __m256 sum_v = _mm256_set1_ps(static_cast<float>(sum));
  const __m256 two = _mm256_set1_ps(2.0f);
  __m256 minimum = _mm256_set1_ps(3.0e38f);
  for (uint32_t s = 0; s < slots; s += 8) {
    const __m256 dot = _mm256_cvtepi32_ps(
        _mm256_loadu_si256(reinterpret_cast<const __m256i*>(dots + s)));
    const __m256 a = _mm256_sub_ps(
        _mm256_loadu_ps(norms + s),
        _mm256_fmadd_ps(sum_v, _mm256_loadu_ps(weights + s), _mm256_mul_ps(two, dot)));
    _mm256_storeu_ps(approx + s, a);
    minimum = _mm256_min_ps(minimum, a);
  }
  __m128 m = _mm_min_ps(_mm256_castps256_ps128(minimum), _mm256_extractf128_ps(minimum, 1));
  m = _mm_min_ps(m, _mm_movehl_ps(m, m));
  m = _mm_min_ss(m, _mm_shuffle_ps(m, m, 1));
  return _mm_cvtss_f32(m);
}

__attribute__((target("avx2,bmi"))) uint32_t CollectBelowAvx2(const float* values,
                                                             uint32_t count, float threshold,
                                                             uint32_t* out) {
  const __m256 t = _mm256_set1_ps(threshold);
  uint32_t n = 0, s = 0;
  for (; s + 8 <= count; s += 8) {
    uint32_t mask = static_cast<uint32_t>(
        _mm256_movemask_ps(_mm256_cmp_ps(_mm256_loadu_ps(values + s), t, _CMP_LE_OQ)));
    while (mask != 0) {
      out[n++] = s + static_cast<uint32_t>(__builtin_ctz(mask));
      mask &= mask - 1;
    }
  }
  for (; s < count; ++s) {
    if (values[s] <= threshold) out[n++] = s;
  }
  return n;
}

__attribute__((target("avx2"))) int32_t LowDotAvx2(const uint8_t* x, const int8_t* low) {
  __m256i acc = _mm256_setzero_si256();
  for (int d = 0; d < kDim; d += 16) {
    const __m256i xv =
        _mm256_cvtepu8_epi16(_mm_loadu_si128(reinterpret_cast<const __m128i*>(x + d)));
    const __m256i lv =
        _mm256_cvtepi8_epi16(_mm_loadu_si128(reinterpret_cast<const __m128i*>(low + d)));
    acc = _mm256_add_epi32(acc, _mm256_madd_epi16(xv, lv));
  }
  __m128i s = _mm_add_epi32(_mm256_castsi256_si128(acc), _mm256_extracti128_si256(acc, 1));
  s = _mm_add_epi32(s, _mm_shuffle_epi32(s, 0x4E));
  s = _mm_add_epi32(s, _mm_shuffle_epi32(s, 0xB1));
  return _mm_cvtsi128_si32(s);
}

// A = norms - (2 dots + sum weights) of 16 slots (FinishRowAvx512 and FinishRowTwoAvx512: the
// same instructions, hence the same values).
__attribute__((target("avx512f,avx512bw,avx512vnni"))) inline __m512 Approx16(
    const int32_t* dots, const float* norms, const float* weights, __m512 sum_v) {
  const __m512 dot = _mm512_cvtepi32_ps(_mm512_loadu_si512(dots));
  return _mm512_sub_ps(_mm512_loadu_ps(norms),
                       _mm512_fmadd_ps(sum_v, _mm512_loadu_ps(weights),
                                       _mm512_mul_ps(_mm512_set1_ps(2.0f), dot)));
}

__attribute__((target("avx512f,avx512bw,avx512vnni"))) float FinishRowAvx512(
    const int32_t* dots, const float* norms, const float* weights, int32_t sum, uint32_t slots,
    float* approx) {
  const __m512 sum_v = _mm512_set1_ps(static_cast<float>(sum));
  __m512 minimum = _mm512_set1_ps(3.0e38f);
  for (uint32_t s = 0; s < slots; s += 16) {
    const __m512 a = Approx16(dots + s, norms + s, weights + s, sum_v);
    _mm512_storeu_ps(approx + s, a);
    minimum = _mm512_min_ps(minimum, a);
  }
  return _mm512_reduce_min_ps(minimum);
}

__attribute__((target("avx512f,avx512bw,avx512vnni,popcnt"))) uint32_t CollectBelowAvx512(
    const float* values, uint32_t count, float threshold, uint32_t* out) {
  // Branch-free: compress the passing lanes' indices in a register, store all 16 (out has room
  // for count + 16), advance by the popcount.
  const __m512 t = _mm512_set1_ps(threshold);
  const __m512i step = _mm512_set1_epi32(16);
  __m512i index = _mm512_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
  uint32_t n = 0, s = 0;
  for (; s + 16 <= count; s += 16) {
    const __mmask16 mask = _mm512_cmp_ps_mask(_mm512_loadu_ps(values + s), t, _CMP_LE_OQ);
    _mm512_storeu_si512(out + n, _mm512_maskz_compress_epi32(mask, index));
    n += static_cast<uint32_t>(__builtin_popcount(mask));
    index = _mm512_add_epi32(index, step);
  }
  if (s < count) {
    const __mmask16 valid = static_cast<__mmask16>((1u << (count - s)) - 1);
    const __mmask16 mask =
        _mm512_mask_cmp_ps_mask(valid, _mm512_maskz_loadu_ps(valid, values + s), t, _CMP_LE_OQ);
    _mm512_storeu_si512(out + n, _mm512_maskz_compress_epi32(mask, index));
    n += static_cast<uint32_t>(__builtin_popcount(mask));
  }
  return n;
}

__attribute__((target("avx512f,avx512bw,avx512vnni"))) int32_t LowDotAvx512(const uint8_t* x,
                                                                          const int8_t* low) {
  __m512i acc = _mm512_dpbusd_epi32(_mm512_setzero_si512(), _mm512_loadu_si512(x),
                                    _mm512_loadu_si512(low));
  acc = _mm512_dpbusd_epi32(acc, _mm512_loadu_si512(x + 64), _mm512_loadu_si512(low + 64));
  return _mm512_reduce_add_epi32(acc);
}

__attribute__((target("avx512f,avx512bw,avx512vnni"))) float FinishRowTwoAvx512(
    const int32_t* dots, const float* norms, const float* weights, int32_t sum, uint32_t slots,
    float* approx, float* second) {
  // FinishRowAvx512's arithmetic, with the two smallest per lane kept.
  const __m512 sum_v = _mm512_set1_ps(static_cast<float>(sum));
  __m512 first_min = _mm512_set1_ps(3.0e38f), second_min = first_min;
  for (uint32_t s = 0; s < slots; s += 16) {
    const __m512 a = Approx16(dots + s, norms + s, weights + s, sum_v);
    _mm512_storeu_ps(approx + s, a);
    second_min = _mm512_min_ps(second_min, _mm512_max_ps(first_min, a));
    first_min = _mm512_min_ps(first_min, a);
  }
  // The second smallest of the row: the smaller of the lanes' second minima and the second
  // smallest lane minimum (one lane holding the smallest removed).
  const float smallest = _mm512_reduce_min_ps(first_min);
  const __mmask16 at = _mm512_cmp_ps_mask(first_min, _mm512_set1_ps(smallest), _CMP_EQ_OQ);
  const __mmask16 one = static_cast<__mmask16>(at & (~at + 1));  // the lowest such lane
  const float other_lanes =
      _mm512_reduce_min_ps(_mm512_mask_mov_ps(first_min, one, _mm512_set1_ps(3.0e38f)));
  *second = std::min(other_lanes, _mm512_reduce_min_ps(second_min));
  return smallest;
}

__attribute__((target("avx512f,avx512bw,avx512vnni,popcnt"))) uint32_t SelectRowAvx512(
    const int32_t* dots, const float* norms, const float* weights, int32_t sum, uint32_t slots,
    uint32_t size, double margin, const uint8_t* x, const int8_t* low_rows,
    const double* exact_norms, float* approx, uint32_t* candidates, uint32_t* num_candidates,
    double* best_score) {
  // The same functions as the separate calls, inlined: the same A, threshold and candidates.
  const double kth = FinishRowAvx512(dots, norms, weights, sum, slots, approx);
  const uint32_t count =
      CollectBelowAvx512(approx, size, static_cast<float>(kth + margin), candidates);
  *num_candidates = count;
  const int64_t offset = 128 * static_cast<int64_t>(sum);
  double best_value = 0.0;
  uint32_t best_index = 0;
  for (uint32_t i = 0; i < count; ++i) {
    const uint32_t j = candidates[i];
    const int64_t coarse_dot = dots[j] + offset;
    const int32_t low_dot = LowDotAvx512(x, low_rows + static_cast<size_t>(j) * kDim);
    const double score = exact_norms[j] - 2.0 * static_cast<double>(coarse_dot) -
                         static_cast<double>(low_dot) / 64.0;
    const bool better = i == 0 || score < best_value;
    best_value = better ? score : best_value;
    best_index = better ? j : best_index;
  }
  *best_score = best_value;
  return best_index;
}

// F of 16 slots (one panel) from their dots and low dots, as two vectors of 8 doubles: exactly
// FinishExactPortable's arithmetic (the integers and the products by 2 and 1/64 are exact, so
// each lane rounds where the scalar code does, twice).
struct Scores16 {
  __m512d lo, hi;  // slots 0-7, 8-15
};

__attribute__((target("avx512f,avx512bw,avx512vnni"))) inline __m512d ExactScores8(
    __m256i dots, __m256i low_dots, const double* norms, __m512d offset) {
  const __m512d coarse_dot = _mm512_add_pd(_mm512_cvtepi32_pd(dots), offset);
  const __m512d a = _mm512_sub_pd(_mm512_loadu_pd(norms), _mm512_add_pd(coarse_dot, coarse_dot));
  return _mm512_sub_pd(a, _mm512_mul_pd(_mm512_cvtepi32_pd(low_dots), _mm512_set1_pd(1.0 / 64.0)));
}

__attribute__((target("avx512f,avx512bw,avx512vnni"))) inline Scores16 ExactScores16(
    __m512i dots, __m512i low_dots, const double* norms, __m512d offset) {
  return {ExactScores8(_mm512_castsi512_si256(dots), _mm512_castsi512_si256(low_dots), norms,
                       offset),
          ExactScores8(_mm512_extracti64x4_epi64(dots, 1), _mm512_extracti64x4_epi64(low_dots, 1),
                       norms + 8, offset)};
}

// Running per-lane minimum of F and its slot (slots as doubles: exact below 2^53). Strict <
// keeps the earlier slot of a lane on ties; Reduce takes the lowest slot among equal minima.
struct ArgMin16 {
  __m512d value[2];
  __m512d slot[2];
};

__attribute__((target("avx512f,avx512bw,avx512vnni"))) inline void ArgMinInit(ArgMin16* m) {
  m->value[0] = m->value[1] = _mm512_set1_pd(std::numeric_limits<double>::infinity());
  m->slot[0] = m->slot[1] = _mm512_setzero_pd();
}

__attribute__((target("avx512f,avx512bw,avx512vnni"))) inline void ArgMinUpdate(
    ArgMin16* m, const Scores16& scores, uint32_t first_slot) {
  const __m512d base = _mm512_set1_pd(static_cast<double>(first_slot));
  const __m512d lanes0 = _mm512_setr_pd(0, 1, 2, 3, 4, 5, 6, 7);
  const __m512d lanes1 = _mm512_setr_pd(8, 9, 10, 11, 12, 13, 14, 15);
  const __mmask8 less0 = _mm512_cmp_pd_mask(scores.lo, m->value[0], _CMP_LT_OQ);
  const __mmask8 less1 = _mm512_cmp_pd_mask(scores.hi, m->value[1], _CMP_LT_OQ);
  m->value[0] = _mm512_mask_mov_pd(m->value[0], less0, scores.lo);
  m->value[1] = _mm512_mask_mov_pd(m->value[1], less1, scores.hi);
  m->slot[0] = _mm512_mask_mov_pd(m->slot[0], less0, _mm512_add_pd(base, lanes0));
  m->slot[1] = _mm512_mask_mov_pd(m->slot[1], less1, _mm512_add_pd(base, lanes1));
}

__attribute__((target("avx512f,avx512bw,avx512vnni"))) inline uint32_t ArgMinReduce(
    const ArgMin16& m, double* best_score) {
  const double best = std::min(_mm512_reduce_min_pd(m.value[0]), _mm512_reduce_min_pd(m.value[1]));
  const __m512d target = _mm512_set1_pd(best);
  const __mmask8 at0 = _mm512_cmp_pd_mask(m.value[0], target, _CMP_EQ_OQ);
  const __mmask8 at1 = _mm512_cmp_pd_mask(m.value[1], target, _CMP_EQ_OQ);
  const double slot = std::min(_mm512_mask_reduce_min_pd(at0, m.slot[0]),
                               _mm512_mask_reduce_min_pd(at1, m.slot[1]));
  *best_score = best;
  return static_cast<uint32_t>(slot);
}

__attribute__((target("avx512f,avx512bw,avx512vnni"))) uint32_t FinishExactAvx512(
    const int32_t* dots, const int32_t* low_dots, const double* norms, int32_t sum,
    uint32_t slots, double* scores, double* best_score) {
  const __m512d offset = _mm512_set1_pd(128.0 * sum);
  ArgMin16 m;
  ArgMinInit(&m);
  for (uint32_t s = 0; s < slots; s += kInt8PanelWidth) {
    const Scores16 f = ExactScores16(_mm512_loadu_si512(dots + s), _mm512_loadu_si512(low_dots + s),
                                     norms + s, offset);
    if (scores != nullptr) {
      _mm512_storeu_pd(scores + s, f.lo);
      _mm512_storeu_pd(scores + s + 8, f.hi);
    }
    ArgMinUpdate(&m, f, s);
  }
  return ArgMinReduce(m, best_score);
}

// NQ queries x NP panels: the dots against the panels and against the low panels accumulate
// side by side (one broadcast of each query quad feeds both), then F and the running minimum.
template <int NQ, int NP>
__attribute__((target("avx512f,avx512bw,avx512vnni"))) inline void ExactTileVnni(
    const uint8_t* const* queries, const int8_t* panels, const int8_t* low_panels,
    const double* norms, const __m512d* offsets, int panel_index, ArgMin16* minima) {
  __m512i acc[NQ][NP], low_acc[NQ][NP];
  for (int q = 0; q < NQ; ++q) {
    for (int p = 0; p < NP; ++p) acc[q][p] = low_acc[q][p] = _mm512_setzero_si512();
  }
  const size_t base = static_cast<size_t>(panel_index) * kInt8PanelBytes;
  for (int k = 0; k < kQuads; ++k) {
    __m512i column[NP], low_column[NP];
    for (int p = 0; p < NP; ++p) {
      column[p] = _mm512_loadu_si512(panels + base + p * kInt8PanelBytes + k * 4 * kInt8PanelWidth);
      low_column[p] =
          _mm512_loadu_si512(low_panels + base + p * kInt8PanelBytes + k * 4 * kInt8PanelWidth);
    }
    for (int q = 0; q < NQ; ++q) {
      int32_t quad;
      std::memcpy(&quad, queries[q] + 4 * k, 4);
      const __m512i xq = _mm512_set1_epi32(quad);
      for (int p = 0; p < NP; ++p) {
        acc[q][p] = _mm512_dpbusd_epi32(acc[q][p], xq, column[p]);
        low_acc[q][p] = _mm512_dpbusd_epi32(low_acc[q][p], xq, low_column[p]);
      }
    }
  }
  for (int q = 0; q < NQ; ++q) {
    for (int p = 0; p < NP; ++p) {
      const uint32_t first_slot = static_cast<uint32_t>((panel_index + p) * kInt8PanelWidth);
      ArgMinUpdate(&minima[q], ExactScores16(acc[q][p], low_acc[q][p], norms + first_slot, offsets[q]),
                   first_slot);
    }
  }
}

template <int NQ>
__attribute__((target("avx512f,avx512bw,avx512vnni"))) void NearestExactVnniRows(
    const uint8_t* const* queries, const int8_t* panels, const int8_t* low_panels,
    int num_panels, const double* norms, const int32_t* sums, uint32_t* best,
    double* best_score) {
  // 2 panels per tile: 16 accumulators + 4 columns + the broadcast fit the 32 zmm registers.
  ArgMin16 minima[NQ];
  __m512d offsets[NQ];
  for (int q = 0; q < NQ; ++q) {
    ArgMinInit(&minima[q]);
    offsets[q] = _mm512_set1_pd(128.0 * sums[q]);
  }
  int p = 0;
  for (; p + 2 <= num_panels; p += 2) {
    ExactTileVnni<NQ, 2>(queries, panels, low_panels, norms, offsets, p, minima);
  }
  if (p < num_panels) ExactTileVnni<NQ, 1>(queries, panels, low_panels, norms, offsets, p, minima);
  for (int q = 0; q < NQ; ++q) best[q] = ArgMinReduce(minima[q], &best_score[q]);
}

__attribute__((target("avx512f,avx512bw,avx512vnni"))) void NearestExactTileVnni(
    const uint8_t* const* queries, int num_queries, const int8_t* panels,
    const int8_t* low_panels, int num_panels, const double* norms, const int32_t* sums,
    uint32_t* best, double* best_score) {
  switch (num_queries) {
    case 1:
      NearestExactVnniRows<1>(queries, panels, low_panels, num_panels, norms, sums, best, best_score);
      break;
    case 2:
      NearestExactVnniRows<2>(queries, panels, low_panels, num_panels, norms, sums, best, best_score);
      break;
    case 3:
      NearestExactVnniRows<3>(queries, panels, low_panels, num_panels, norms, sums, best, best_score);
      break;
    default:
      NearestExactVnniRows<4>(queries, panels, low_panels, num_panels, norms, sums, best, best_score);
      break;
  }
}

// ---- The integral search: one int8 pass, F exact in int32, (F, slot) keys as int64 so that
// the smallest key is the lexicographic (F, slot) minimum; per lane the k (1 or 2) smallest
// keys of the slots it has seen, merged across the 16 lanes at the end.
struct IntegralMinima {
  __m512i first[2];   // lanes' smallest key: slots 0-7, 8-15 of each panel
  __m512i second[2];  // their second smallest (k = 2)
};

template <int NQ, int NP>
__attribute__((target("avx512f,avx512bw,avx512vnni"))) inline void IntegralTileVnni(
    const uint8_t* const* queries, const int8_t* panels, const int32_t* norms,
    const __m512i* offsets, int panel_index, uint32_t k, IntegralMinima* minima) {
  __m512i acc[NQ][NP];
  AccumulateTileVnni<NQ, NP>(queries, panels, panel_index, acc);
  const __m512i lanes = _mm512_setr_epi64(0, 1, 2, 3, 4, 5, 6, 7);
  for (int p = 0; p < NP; ++p) {
    const int first_slot = (panel_index + p) * kInt8PanelWidth;
    const __m512i norm = _mm512_loadu_si512(norms + first_slot);
    const __m512i slots[2] = {_mm512_add_epi64(lanes, _mm512_set1_epi64(first_slot)),
                              _mm512_add_epi64(lanes, _mm512_set1_epi64(first_slot + 8))};
    for (int q = 0; q < NQ; ++q) {
      // F = |c|^2 - 2 dot - 256 sum; |F| < 2^31 (int8_centroids.h), so F * 2^32 as a shifted
      // sign extension is exact and the slot fills the low half.
      const __m512i f = _mm512_sub_epi32(_mm512_sub_epi32(norm, _mm512_add_epi32(acc[q][p], acc[q][p])),
                                         offsets[q]);
      const __m512i wide[2] = {_mm512_cvtepi32_epi64(_mm512_castsi512_si256(f)),
                               _mm512_cvtepi32_epi64(_mm512_extracti64x4_epi64(f, 1))};
      for (int h = 0; h < 2; ++h) {
        const __m512i key = _mm512_or_si512(_mm512_slli_epi64(wide[h], 32), slots[h]);
        if (k == 2) {
          minima[q].second[h] =
              _mm512_min_epi64(minima[q].second[h], _mm512_max_epi64(minima[q].first[h], key));
        }
        minima[q].first[h] = _mm512_min_epi64(minima[q].first[h], key);
      }
    }
  }
}

template <int NQ>
__attribute__((target("avx512f,avx512bw,avx512vnni"))) void NearestIntegralVnniRows(
    const uint8_t* const* queries, const int8_t* panels, int num_panels, const int32_t* norms,
    const int32_t* sums, uint32_t k, int64_t* keys) {
  IntegralMinima minima[NQ];
  __m512i offsets[NQ];
  const __m512i none = _mm512_set1_epi64(std::numeric_limits<int64_t>::max());
  for (int q = 0; q < NQ; ++q) {
    minima[q].first[0] = minima[q].first[1] = minima[q].second[0] = minima[q].second[1] = none;
    offsets[q] = _mm512_set1_epi32(256 * sums[q]);
  }
  // 4 panels per tile, as the dot tile: 16 accumulators + 4 columns.
  int p = 0;
  for (; p + 4 <= num_panels; p += 4) {
    IntegralTileVnni<NQ, 4>(queries, panels, norms, offsets, p, k, minima);
  }
  switch (num_panels - p) {
    case 3: IntegralTileVnni<NQ, 3>(queries, panels, norms, offsets, p, k, minima); break;
    case 2: IntegralTileVnni<NQ, 2>(queries, panels, norms, offsets, p, k, minima); break;
    case 1: IntegralTileVnni<NQ, 1>(queries, panels, norms, offsets, p, k, minima); break;
    default: break;
  }
  for (int q = 0; q < NQ; ++q) {
    const IntegralMinima& m = minima[q];
    const int64_t best = _mm512_reduce_min_epi64(_mm512_min_epi64(m.first[0], m.first[1]));
    keys[q * k] = best;
    if (k == 2) {
      // Keys are distinct (the slot is in them): the second smallest is another lane's
      // smallest or the runner-up of the best one's lane.
      const __m512i target = _mm512_set1_epi64(best);
      const __m512i rest0 = _mm512_mask_mov_epi64(
          m.first[0], _mm512_cmpeq_epi64_mask(m.first[0], target), m.second[0]);
      const __m512i rest1 = _mm512_mask_mov_epi64(
          m.first[1], _mm512_cmpeq_epi64_mask(m.first[1], target), m.second[1]);
      keys[q * k + 1] = _mm512_reduce_min_epi64(_mm512_min_epi64(rest0, rest1));
    }
  }
}

__attribute__((target("avx512f,avx512bw,avx512vnni"))) void NearestIntegralTileVnni(
    const uint8_t* const* queries, int num_queries, const int8_t* panels, int num_panels,
    const int32_t* norms, const int32_t* sums, uint32_t k, int64_t* keys) {
  switch (num_queries) {
    case 1: NearestIntegralVnniRows<1>(queries, panels, num_panels, norms, sums, k, keys); break;
    case 2: NearestIntegralVnniRows<2>(queries, panels, num_panels, norms, sums, k, keys); break;
    case 3: NearestIntegralVnniRows<3>(queries, panels, num_panels, norms, sums, k, keys); break;
    default: NearestIntegralVnniRows<4>(queries, panels, num_panels, norms, sums, k, keys); break;
  }
}

}  // namespace

bool CpuHasAvx512Vnni() {
  static const bool has = __builtin_cpu_supports("avx512f") &&
                          __builtin_cpu_supports("avx512bw") &&
                          __builtin_cpu_supports("avx512vnni");
  return has;
}

const Int8Kernels& PortableInt8Kernels() {
  static const Int8Kernels kernels{&DotTilePortable,    &FinishRowPortable,
                                   &CollectBelowPortable, &LowDotPortable,
                                   &FinishExactPortable,  nullptr,
                                   nullptr,               nullptr,
                                   nullptr,               "int8-portable",
                                   false,                 false};
  return kernels;
}

const Int8Kernels* Avx2Int8Kernels() {
  static const Int8Kernels kernels{&DotTileAvx2,        &FinishRowAvx2,
                                   &CollectBelowAvx2,    &LowDotAvx2,
                                   &FinishExactPortable, nullptr,
                                   nullptr,              nullptr,
                                   nullptr,              "int8-avx2",
                                   true,                 true};
  return CpuHasAvx2Fma() ? &kernels : nullptr;
}

const Int8Kernels* Avx512VnniInt8Kernels() {
  static const Int8Kernels kernels{&DotTileVnni,        &FinishRowAvx512,
                                   &CollectBelowAvx512, &LowDotAvx512,
                                   &FinishExactAvx512,  &NearestExactTileVnni,
                                   &SelectRowAvx512,    &FinishRowTwoAvx512,
                                   &NearestIntegralTileVnni, "int8-avx512vnni",
                                   true,                false};
  return CpuHasAvx512Vnni() ? &kernels : nullptr;
}

}  // namespace cpfloc::index_internal
