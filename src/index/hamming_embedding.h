// Hamming embedding (METHOD.md "Hamming Embedding"): a random orthogonal projection P (B x 128),
// per-word per-bit median thresholds, B-bit signatures and their Hamming distance.
#pragma once

#include <bit>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <vector>

#include "index/centroid_panels.h"
#include "index/int16_projection.h"
#include "model/views.h"
#include "util/status.h"

namespace cpfloc {

inline constexpr uint32_t kDefaultSignatureBits = 64;  // B of METHOD.md (SF-0 uses 128)

// B must be 64 or 128.
Status ValidateSignatureBits(uint32_t bits);

// The first `bits` rows (row-major, bits x 128) of a random orthogonal 128 x 128 matrix: the
// Q factor (positive diagonal of R) of a Gaussian matrix, i.e. Gram-Schmidt on Gaussian rows.
// Bit-reproducible across platforms for a seed: own Gaussian sampling from std::mt19937_64 and
// only exactly rounded arithmetic. The first 64 rows for B = 128 equal those for B = 64.
StatusOr<std::vector<float>> MakeRandomOrthogonalProjection(uint32_t bits, uint64_t seed);

// Thresholds (num_words x bits, row-major): for word w and bit i the median of (P x)_i over the
// items whose word is w (x = the item's descriptor as float; the mean of the two middle values
// for an even count). Words without items get the median over all items (there is nothing to
// balance for them; the global median keeps their bits informative), or 0 when count == 0.
// Projections use the same float arithmetic as ComputeSignature.
StatusOr<std::vector<float>> ComputeMedianThresholds(std::span<const float> projection,
                                                     uint32_t bits, uint32_t num_words,
                                                     std::span<const uint32_t> word_of_item,
                                                     std::span<const uint8_t> descriptors_of_items,
                                                     size_t count);

// (P x)_i for i < bits, float accumulation over d = 0..127 in order (reference arithmetic).
void ProjectDescriptor(std::span<const float> projection, uint32_t bits, const uint8_t* descriptor,
                       float* projected);

// bit i = (P x)_i > thresholds[word][i]; bit i is bit i % 64 of signature_out[i / 64].
// Preconditions (validated model): word < number of thresholded words; B in {64, 128}.
void ComputeSignature(const HammingEmbeddingView& embedding, uint32_t word,
                      const uint8_t* descriptor, uint64_t* signature_out);

inline uint32_t HammingDistance(const uint64_t* a, const uint64_t* b, uint32_t words) {
  uint32_t distance = 0;
  for (uint32_t i = 0; i < words; ++i) distance += std::popcount(a[i] ^ b[i]);
  return distance;
}

// Batch signatures for a query's descriptors: the projection is kept transposed for the AVX2
// kernel, and rounded to int16 for an AVX-512 VNNI first pass where the CPU has it (bits too
// close to their threshold are recomputed in float, so every path gives the same signatures).
// Holds the view's thresholds span: the model must outlive the embedder.
class HammingEmbedder {
 public:
  // allow_int16 = false keeps the float kernel only (tests compare the two).
  static StatusOr<HammingEmbedder> Create(const HammingEmbeddingView& embedding,
                                          bool allow_simd = true, bool allow_int16 = true);

  uint32_t signature_bits() const { return bits_; }
  uint32_t words_per_signature() const { return bits_ / 64; }
  uint32_t num_words() const { return num_words_; }
  bool uses_simd() const { return kernels_->simd; }
  bool uses_int16() const { return int16_.has_value(); }

  // signatures_out[i * words_per_signature() ...] = signature of descriptor i in word words[i].
  // Fails on short spans or a word >= num_words() (naming the index).
  Status ComputeSignatures(std::span<const uint32_t> words, std::span<const uint8_t> descriptors,
                           size_t count, std::span<uint64_t> signatures_out) const;

 private:
  HammingEmbedder() = default;
  uint32_t bits_ = 0;
  uint32_t num_words_ = 0;
  std::span<const float> thresholds_;
  const index_internal::Kernels* kernels_ = nullptr;
  index_internal::CentroidPanels projection_;  // one group: the B rows of P
  std::optional<index_internal::Int16Projection> int16_;

  // Float signatures (in tiles of up to 4) of the descriptors indices[0..count), or of
  // descriptors 0..count when `indices` is null.
  void FloatSignatures(std::span<const uint32_t> words, const uint8_t* descriptors, size_t count,
                       const size_t* indices, uint64_t* signatures_out) const;
};

}  // namespace cpfloc
