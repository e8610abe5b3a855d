#include "index/hamming_embedding.h"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <random>
#include <string>

#include "index/deterministic_random.h"

// This file is compiled with -ffp-contract=off (CMakeLists.txt): the projection and the
// reference arithmetic must not depend on whether the compiler fuses multiply-adds.

namespace cpfloc {

using index_internal::kDim;
using index_internal::kMaxTileQueries;
using index_internal::kPanelWidth;

Status ValidateSignatureBits(uint32_t bits) {
  if (bits != 64 && bits != 128) {
    return InvalidArgumentError("signature_bits is " + std::to_string(bits) +
                                "; must be 64 or 128");
  }
  return Status::Ok();
}

StatusOr<std::vector<float>> MakeRandomOrthogonalProjection(uint32_t bits, uint64_t seed) {
  CPFLOC_RETURN_IF_ERROR(ValidateSignatureBits(bits));
  std::mt19937_64 rng(seed);
  index_internal::PortableGaussian gaussian;
  std::vector<double> rows(static_cast<size_t>(bits) * kDim);
  for (double& value : rows) value = gaussian(rng);
  // Modified Gram-Schmidt, applied twice per row ("twice is enough") for orthogonality to double
  // precision. Row i of the result is row i of Q^T for G^T = Q R with R's diagonal positive.
  for (uint32_t i = 0; i < bits; ++i) {
    double* v = rows.data() + static_cast<size_t>(i) * kDim;
    for (int pass = 0; pass < 2; ++pass) {
      for (uint32_t j = 0; j < i; ++j) {
        const double* q = rows.data() + static_cast<size_t>(j) * kDim;
        double dot = 0.0;
        for (int d = 0; d < kDim; ++d) dot += q[d] * v[d];
        for (int d = 0; d < kDim; ++d) v[d] -= dot * q[d];
      }
    }
    double norm = 0.0;
    for (int d = 0; d < kDim; ++d) norm += v[d] * v[d];
    norm = std::sqrt(norm);
    // A Gaussian row in the span of the previous ones has probability zero; guard anyway.
    if (!(norm > 1e-12)) return InternalError("MakeRandomOrthogonalProjection: degenerate sample");
    for (int d = 0; d < kDim; ++d) v[d] /= norm;
  }
  return std::vector<float>(rows.begin(), rows.end());
}

void ProjectDescriptor(std::span<const float> projection, uint32_t bits, const uint8_t* descriptor,
                       float* projected) {
  for (uint32_t i = 0; i < bits; ++i) {
    const float* row = projection.data() + static_cast<size_t>(i) * kDim;
    float acc = 0.0f;
    for (int d = 0; d < kDim; ++d) acc += row[d] * static_cast<float>(descriptor[d]);
    projected[i] = acc;
  }
}

namespace {

// Median of values (reordered); the mean of the two middle values for an even count.
float Median(std::vector<float>& values) {
  const size_t n = values.size();
  const auto middle = values.begin() + n / 2;
  std::nth_element(values.begin(), middle, values.end());
  if (n % 2 == 1) return *middle;
  const float below = *std::max_element(values.begin(), middle);
  return 0.5f * (below + *middle);
}

// Projections (count x bits) of a list of items with the portable kernel: the same float
// operations, in the same order, as ProjectDescriptor.
void ProjectItems(const index_internal::CentroidPanels& panels, uint32_t bits,
                  const uint8_t* descriptors, const uint32_t* items, size_t count, float* out) {
  const index_internal::Kernels& kernels = index_internal::PortableKernels();
  float rows[kMaxTileQueries][kDim];
  const float* pointers[kMaxTileQueries] = {rows[0], rows[1], rows[2], rows[3]};
  for (size_t i = 0; i < count; i += kMaxTileQueries) {
    const int n = static_cast<int>(std::min<size_t>(kMaxTileQueries, count - i));
    for (int q = 0; q < n; ++q) {
      index_internal::DescriptorToFloat(descriptors + static_cast<size_t>(items[i + q]) * kDim,
                                        rows[q]);
    }
    kernels.score_tile(pointers, n, panels.group_panels(0),
                       static_cast<int>(panels.group_num_panels(0)), nullptr, 1.0f,
                       out + i * bits, bits);
  }
}

}  // namespace

StatusOr<std::vector<float>> ComputeMedianThresholds(std::span<const float> projection,
                                                     uint32_t bits, uint32_t num_words,
                                                     std::span<const uint32_t> word_of_item,
                                                     std::span<const uint8_t> descriptors_of_items,
                                                     size_t count) {
  CPFLOC_RETURN_IF_ERROR(ValidateSignatureBits(bits));
  if (projection.size() != static_cast<size_t>(bits) * kDim) {
    return InvalidArgumentError("ComputeMedianThresholds: projection holds " +
                                std::to_string(projection.size()) + " floats; B = " +
                                std::to_string(bits) + " needs " + std::to_string(bits * kDim));
  }
  if (word_of_item.size() < count) {
    return InvalidArgumentError("ComputeMedianThresholds: word_of_item holds " +
                                std::to_string(word_of_item.size()) + " entries; count is " +
                                std::to_string(count));
  }
  if (descriptors_of_items.size() / kDim < count) {
    return InvalidArgumentError("ComputeMedianThresholds: descriptors hold " +
                                std::to_string(descriptors_of_items.size()) + " bytes; " +
                                std::to_string(count) + " items need " +
                                std::to_string(count * kDim));
  }
  if (count > UINT32_MAX) {
    return InvalidArgumentError("ComputeMedianThresholds: " + std::to_string(count) +
                                " items; at most 2^32 - 1 supported");
  }
  for (size_t i = 0; i < count; ++i) {
    if (word_of_item[i] >= num_words) {
      return InvalidArgumentError("ComputeMedianThresholds: word_of_item[" + std::to_string(i) +
                                  "] is " + std::to_string(word_of_item[i]) +
                                  "; must be < num_words (" + std::to_string(num_words) + ")");
    }
  }

  // P transposed into panels (one group of `bits` rows).
  const uint32_t all_rows[2] = {0, bits};
  const index_internal::CentroidPanels panels(projection, all_rows);

  // Items grouped by word (counting sort, item order kept).
  std::vector<uint32_t> offsets(static_cast<size_t>(num_words) + 1, 0);
  for (size_t i = 0; i < count; ++i) ++offsets[word_of_item[i] + 1];
  for (uint32_t w = 0; w < num_words; ++w) offsets[w + 1] += offsets[w];
  std::vector<uint32_t> items(count);
  {
    std::vector<uint32_t> cursor(offsets.begin(), offsets.end() - 1);
    for (size_t i = 0; i < count; ++i) items[cursor[word_of_item[i]]++] = static_cast<uint32_t>(i);
  }

  std::vector<float> thresholds(static_cast<size_t>(num_words) * bits, 0.0f);
  std::vector<float> projected;
  std::vector<float> column;
  bool any_empty_word = false;
  for (uint32_t w = 0; w < num_words; ++w) {
    const uint32_t n = offsets[w + 1] - offsets[w];
    if (n == 0) {
      any_empty_word = true;
      continue;
    }
    projected.resize(static_cast<size_t>(n) * bits);
    ProjectItems(panels, bits, descriptors_of_items.data(), items.data() + offsets[w], n,
                 projected.data());
    column.resize(n);
    for (uint32_t b = 0; b < bits; ++b) {
      for (uint32_t k = 0; k < n; ++k) column[k] = projected[static_cast<size_t>(k) * bits + b];
      thresholds[static_cast<size_t>(w) * bits + b] = Median(column);
    }
  }

  if (any_empty_word && count > 0) {
    projected.resize(count * bits);
    ProjectItems(panels, bits, descriptors_of_items.data(), items.data(), count, projected.data());
    std::vector<float> global(bits);
    column.resize(count);
    for (uint32_t b = 0; b < bits; ++b) {
      for (size_t k = 0; k < count; ++k) column[k] = projected[k * bits + b];
      global[b] = Median(column);
    }
    for (uint32_t w = 0; w < num_words; ++w) {
      if (offsets[w + 1] != offsets[w]) continue;
      std::copy(global.begin(), global.end(), thresholds.begin() + static_cast<size_t>(w) * bits);
    }
  }
  return thresholds;
}

void ComputeSignature(const HammingEmbeddingView& embedding, uint32_t word,
                      const uint8_t* descriptor, uint64_t* signature_out) {
  const uint32_t bits = embedding.signature_bits;
  assert(bits == 64 || bits == 128);
  assert(embedding.thresholds.size() >= (static_cast<size_t>(word) + 1) * bits);
  float projected[128];
  ProjectDescriptor(embedding.projection, bits, descriptor, projected);
  const float* threshold = embedding.thresholds.data() + static_cast<size_t>(word) * bits;
  for (uint32_t w = 0; w < bits / 64; ++w) {
    uint64_t value = 0;
    for (uint32_t b = 0; b < 64; ++b) {
      value |= static_cast<uint64_t>(projected[w * 64 + b] > threshold[w * 64 + b]) << b;
    }
    signature_out[w] = value;
  }
}

StatusOr<HammingEmbedder> HammingEmbedder::Create(const HammingEmbeddingView& embedding,
                                                  bool allow_simd, bool allow_int16) {
  const uint32_t bits = embedding.signature_bits;
  CPFLOC_RETURN_IF_ERROR(ValidateSignatureBits(bits));
  if (embedding.words_per_signature != bits / 64) {
    return InvalidArgumentError("Hamming embedding: words_per_signature is " +
                                std::to_string(embedding.words_per_signature) + "; B = " +
                                std::to_string(bits) + " needs " + std::to_string(bits / 64));
  }
  if (embedding.projection.size() != static_cast<size_t>(bits) * kDim) {
    return InvalidArgumentError("Hamming embedding: projection holds " +
                                std::to_string(embedding.projection.size()) + " floats; B = " +
                                std::to_string(bits) + " needs " + std::to_string(bits * kDim));
  }
  if (embedding.thresholds.size() % bits != 0 || embedding.thresholds.size() / bits > UINT32_MAX) {
    return InvalidArgumentError("Hamming embedding: thresholds hold " +
                                std::to_string(embedding.thresholds.size()) +
                                " floats; must be num_words x B (B = " + std::to_string(bits) + ")");
  }
  HammingEmbedder embedder;
  embedder.bits_ = bits;
  embedder.num_words_ = static_cast<uint32_t>(embedding.thresholds.size() / bits);
  embedder.thresholds_ = embedding.thresholds;
  embedder.kernels_ = &index_internal::SelectKernels(allow_simd);
  const uint32_t all_rows[2] = {0, bits};
  embedder.projection_ = index_internal::CentroidPanels(embedding.projection, all_rows);
  if (allow_simd && allow_int16) {
    embedder.int16_ = index_internal::Int16Projection::Create(embedding.projection, bits);
  }
  return embedder;
}

Status HammingEmbedder::ComputeSignatures(std::span<const uint32_t> words,
                                          std::span<const uint8_t> descriptors, size_t count,
                                          std::span<uint64_t> signatures_out) const {
  const uint32_t words_per_signature = bits_ / 64;
  if (words.size() < count || descriptors.size() / kDim < count ||
      signatures_out.size() / words_per_signature < count) {
    return InvalidArgumentError(
        "ComputeSignatures: count is " + std::to_string(count) + " but words hold " +
        std::to_string(words.size()) + ", descriptors " + std::to_string(descriptors.size()) +
        " bytes (128 each), signatures_out " + std::to_string(signatures_out.size()) +
        " uint64 (" + std::to_string(words_per_signature) + " each)");
  }
  for (size_t i = 0; i < count; ++i) {
    if (words[i] >= num_words_) {
      return InvalidArgumentError("ComputeSignatures: words[" + std::to_string(i) + "] is " +
                                  std::to_string(words[i]) + "; must be < " +
                                  std::to_string(num_words_));
    }
  }
  if (!int16_) {
    FloatSignatures(words, descriptors.data(), count, nullptr, signatures_out.data());
    return Status::Ok();
  }
  // int16 first pass; the few descriptors with an undecided bit go through the float kernel.
  thread_local std::vector<size_t> undecided;
  undecided.clear();
  constexpr int kTile = index_internal::kInt16TileQueries;
  for (size_t i = 0; i < count; i += kTile) {
    const int n = static_cast<int>(std::min<size_t>(kTile, count - i));
    const uint8_t* rows[kTile];
    const float* thresholds[kTile];
    for (int q = 0; q < n; ++q) {
      rows[q] = descriptors.data() + (i + q) * kDim;
      thresholds[q] = thresholds_.data() + static_cast<size_t>(words[i + q]) * bits_;
    }
    // The next tile's threshold rows (one random row of B floats per descriptor's word).
    for (size_t q = i + kTile; q < std::min(count, i + 2 * kTile); ++q) {
      const float* row = thresholds_.data() + static_cast<size_t>(words[q]) * bits_;
      for (uint32_t line = 0; line < bits_; line += 16) __builtin_prefetch(row + line);
    }
    const uint32_t ambiguous =
        int16_->SignTile(rows, n, thresholds, signatures_out.data() + i * words_per_signature);
    for (int q = 0; q < n; ++q) {
      if (ambiguous & (1u << q)) undecided.push_back(i + q);
    }
  }
  FloatSignatures(words, descriptors.data(), undecided.size(), undecided.data(), signatures_out.data());
  return Status::Ok();
}

void HammingEmbedder::FloatSignatures(std::span<const uint32_t> words, const uint8_t* descriptors,
                                      size_t count, const size_t* indices,
                                      uint64_t* signatures_out) const {
  const auto index_at = [&](size_t k) { return indices != nullptr ? indices[k] : k; };
  const uint32_t words_per_signature = bits_ / 64;
  float rows[kMaxTileQueries][kDim];
  float projected[kMaxTileQueries][128];
  const float* pointers[kMaxTileQueries] = {rows[0], rows[1], rows[2], rows[3]};
  const int num_panels = static_cast<int>(projection_.group_num_panels(0));
  for (size_t start = 0; start < count; start += kMaxTileQueries) {
    const int n = static_cast<int>(std::min<size_t>(kMaxTileQueries, count - start));
    for (int q = 0; q < n; ++q) {
      index_internal::DescriptorToFloat(descriptors + index_at(start + q) * kDim, rows[q]);
    }
    kernels_->score_tile(pointers, n, projection_.group_panels(0), num_panels, nullptr, 1.0f,
                         projected[0], 128);
    for (int q = 0; q < n; ++q) {
      const size_t i = index_at(start + q);
      kernels_->pack_greater(projected[q], thresholds_.data() + static_cast<size_t>(words[i]) * bits_,
                             bits_, signatures_out + i * words_per_signature);
    }
  }
}

}  // namespace cpfloc
