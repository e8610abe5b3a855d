#include "index/int16_projection.h"

#include <immintrin.h>

#include <algorithm>
#include <cmath>

#include "index/int8_kernels.h"

namespace cpfloc::index_internal {
namespace {

constexpr int kDims = 128;
constexpr int kPairs = kDims / 2;
constexpr int kRowsPerGroup = 16;

// Dot products of up to 4 descriptors at once, so that 4 x groups independent accumulator
// chains hide vpdpwssd's latency; then the decided bits and the undecided mask per descriptor.
template <int NQ>
__attribute__((target("avx512f,avx512bw,avx512vnni"))) uint32_t SignTileVnni(
    const uint8_t* const* descriptors, const float* const* thresholds, const int16_t* panels,
    uint32_t bits, float inverse_scale, float margin_per_l1, uint64_t* signatures) {
  const int groups = static_cast<int>(bits) / kRowsPerGroup;
  // Dimension pairs as int32 (x[2k] | x[2k+1] << 16): the broadcast operand of vpdpwssd.
  alignas(64) int32_t pairs[NQ][kPairs];
  int32_t l1[NQ];
  for (int q = 0; q < NQ; ++q) {
    const uint8_t* x = descriptors[q];
    l1[q] = 0;
    for (int k = 0; k < kPairs; ++k) {
      pairs[q][k] = static_cast<int32_t>(x[2 * k]) | (static_cast<int32_t>(x[2 * k + 1]) << 16);
      l1[q] += x[2 * k] + x[2 * k + 1];
    }
  }
  uint32_t ambiguous = 0;
  // Row groups in blocks of 4 (B = 64: one block; B = 128: two).
  for (int g0 = 0; g0 < groups; g0 += 4) {
    __m512i acc[NQ][4];
    for (int q = 0; q < NQ; ++q) {
      for (int g = 0; g < 4; ++g) acc[q][g] = _mm512_setzero_si512();
    }
    for (int k = 0; k < kPairs; ++k) {
      __m512i panel[4];
      for (int g = 0; g < 4; ++g) {
        panel[g] = _mm512_loadu_si512(panels + (static_cast<size_t>(g0 + g) * kPairs + k) * 32);
      }
      for (int q = 0; q < NQ; ++q) {
        const __m512i pair = _mm512_set1_epi32(pairs[q][k]);
        for (int g = 0; g < 4; ++g) acc[q][g] = _mm512_dpwssd_epi32(acc[q][g], pair, panel[g]);
      }
    }
    // |value - threshold| > band decides the bit; the band adds a relative term for the int32 ->
    // float conversion and the product with the (float) inverse scale.
    const __m512 inverse = _mm512_set1_ps(inverse_scale);
    const __m512 relative = _mm512_set1_ps(1e-6f);
    for (int q = 0; q < NQ; ++q) {
      const __m512 margin = _mm512_set1_ps(margin_per_l1 * static_cast<float>(l1[q]) + 1e-4f);
      uint64_t word = 0;
      __mmask16 undecided = 0;
      for (int g = 0; g < 4; ++g) {
        const __m512 value = _mm512_mul_ps(_mm512_maskz_cvtepi32_ps(0xFFFF, acc[q][g]), inverse);
        const __m512 difference =
            _mm512_sub_ps(value, _mm512_loadu_ps(thresholds[q] + (g0 + g) * kRowsPerGroup));
        const __m512 band = _mm512_fmadd_ps(_mm512_abs_ps(value), relative, margin);
        const __mmask16 above = _mm512_cmp_ps_mask(difference, band, _CMP_GT_OQ);
        const __mmask16 below =
            _mm512_cmp_ps_mask(difference, _mm512_sub_ps(_mm512_setzero_ps(), band), _CMP_LT_OQ);
        undecided |= static_cast<__mmask16>(~(above | below));
        word |= static_cast<uint64_t>(above) << (16 * g);
      }
      signatures[static_cast<size_t>(q) * (bits / 64) + g0 / 4] = word;
      if (undecided != 0) ambiguous |= 1u << q;
    }
  }
  return ambiguous;
}

}  // namespace

std::optional<Int16Projection> Int16Projection::Create(std::span<const float> projection, uint32_t bits) {
  if (!CpuHasAvx512Vnni() || bits == 0 || bits % 64 != 0 || bits > 128 ||
      projection.size() != static_cast<size_t>(bits) * kDims) {
    return std::nullopt;
  }
  float max_abs = 0.0f;
  for (float p : projection) max_abs = std::max(max_abs, std::abs(p));
  if (!(max_abs > 0.0f) || !std::isfinite(max_abs)) return std::nullopt;
  Int16Projection result;
  result.bits_ = bits;
  // |Q| <= 32767; a uint8 x int16 pair sum stays far inside int32 (128 * 255 * 32767 < 2^31).
  const double scale = 32767.0 / max_abs;
  result.inverse_scale_ = static_cast<float>(1.0 / scale);
  const double rounding_bound = 0.5 / scale;                        // per unit of L1(x)
  const double float_bound = 129.0 * std::ldexp(1.0, -24) * max_abs;  // the float kernel's error
  result.margin_per_l1_ = static_cast<float>(2.0 * (rounding_bound + float_bound));
  const int groups = static_cast<int>(bits) / kRowsPerGroup;
  result.panels_.resize(static_cast<size_t>(groups) * kPairs * 32);
  for (int g = 0; g < groups; ++g) {
    for (int k = 0; k < kPairs; ++k) {
      for (int r = 0; r < kRowsPerGroup; ++r) {
        const size_t row = static_cast<size_t>(g) * kRowsPerGroup + r;
        for (int j = 0; j < 2; ++j) {
          const double value = std::nearbyint(projection[row * kDims + 2 * k + j] * scale);
          result.panels_[(static_cast<size_t>(g) * kPairs + k) * 32 + r * 2 + j] =
              static_cast<int16_t>(value);
        }
      }
    }
  }
  return result;
}

uint32_t Int16Projection::SignTile(const uint8_t* const* descriptors, int num_queries,
                                   const float* const* thresholds, uint64_t* signatures) const {
  switch (num_queries) {
    case 1: return SignTileVnni<1>(descriptors, thresholds, panels_.data(), bits_, inverse_scale_, margin_per_l1_, signatures);
    case 2: return SignTileVnni<2>(descriptors, thresholds, panels_.data(), bits_, inverse_scale_, margin_per_l1_, signatures);
    case 3: return SignTileVnni<3>(descriptors, thresholds, panels_.data(), bits_, inverse_scale_, margin_per_l1_, signatures);
    default: return SignTileVnni<4>(descriptors, thresholds, panels_.data(), bits_, inverse_scale_, margin_per_l1_, signatures);
  }
}

}  // namespace cpfloc::index_internal
