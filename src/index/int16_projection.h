// The Hamming-embedding projection rounded to int16, for an AVX-512 VNNI (`vpdpwssd`) first pass
// whose bits are exact wherever they are far enough from their threshold.
//
// The projection P (B x 128, |P| <= 1) is stored as Q = round(P * scale). For a uint8 descriptor
// x the integer dot Q_i . x / scale differs from the real P_i . x by at most L1(x) * 0.5 / scale,
// and the float kernel's value by at most a further 128 * 2^-24 * max|P| * L1(x) (its
// accumulation error). A bit whose approximate value is more than twice that bound away from
// its threshold is decided; the others are left to the float kernel, so the signatures equal the
// float path's bit for bit.
#pragma once

#include <cstdint>
#include <optional>
#include <span>
#include <vector>

namespace cpfloc::index_internal {

// Descriptors projected together (one register tile).
inline constexpr int kInt16TileQueries = 4;

class Int16Projection {
 public:
  // Null when the CPU lacks AVX-512 VNNI. `projection` is bits x 128 row-major, bits % 16 == 0.
  static std::optional<Int16Projection> Create(std::span<const float> projection, uint32_t bits);

  uint32_t bits() const { return bits_; }

  // For q < num_queries (1..kInt16TileQueries): signature words of descriptor q from the
  // thresholds thresholds[q][0..bits) (bit i = value_i > threshold_i), written to
  // signatures[q * bits / 64 ...]; returns a mask with bit q set when some bit of descriptor q
  // was too close to its threshold to decide (its signature must then be computed in float).
  uint32_t SignTile(const uint8_t* const* descriptors, int num_queries,
                    const float* const* thresholds, uint64_t* signatures) const;

 private:
  Int16Projection() = default;
  uint32_t bits_ = 0;
  float inverse_scale_ = 0.0f;
  float margin_per_l1_ = 0.0f;  // twice the bound per unit of L1(x)
  // For dimension pair k (dims 2k, 2k+1) and row group g (rows 16g..16g+15): 16 x 2 int16,
  // row-major within the pair: [g][k][row][2].
  std::vector<int16_t> panels_;
};

}  // namespace cpfloc::index_internal
