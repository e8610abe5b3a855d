#include "work_floor.h"

#include <immintrin.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <numeric>

#include "index/int8_kernels.h"
#include "matching/inverted_file_matcher.h"
#include "util/timer.h"

namespace cpfloc::bench {
namespace {

using index_internal::Int8Kernels;
using index_internal::kInt8PanelBytes;
using index_internal::kInt8PanelWidth;
using index_internal::kInt8TileQueries;

const Int8Kernels& FastestInt8() {
  if (const Int8Kernels* k = index_internal::Avx512VnniInt8Kernels()) return *k;
  if (const Int8Kernels* k = index_internal::Avx2Int8Kernels()) return *k;
  return index_internal::PortableInt8Kernels();
}

// Distances of the `count` descriptors of one word against its entries [begin, end), 64-bit
// signatures, 8 entries per step; returns the number within tau.
__attribute__((target("avx512f,avx512vl,avx512vpopcntdq"))) uint64_t CountGroupAvx512(
    const uint64_t* signatures, uint32_t begin, uint32_t end, const uint64_t* queries,
    uint32_t count, uint32_t tau) {
  const __m512i threshold = _mm512_set1_epi64(tau);
  __m512i hits = _mm512_setzero_si512();
  const __m512i one = _mm512_set1_epi64(1);
  for (uint32_t d0 = 0; d0 < count; d0 += 8) {  // 8 descriptors per pass over the list
    const uint32_t batch = std::min<uint32_t>(8, count - d0);
    __m512i q[8];
    for (uint32_t d = 0; d < batch; ++d) q[d] = _mm512_set1_epi64(static_cast<long long>(queries[d0 + d]));
    for (uint32_t e = begin; e < end; e += 8) {
      const __mmask8 valid = end - e >= 8 ? static_cast<__mmask8>(0xFF)
                                          : static_cast<__mmask8>((1u << (end - e)) - 1);
      const __m512i s = _mm512_maskz_loadu_epi64(valid, signatures + e);
      for (uint32_t d = 0; d < batch; ++d) {
        const __m512i h = _mm512_popcnt_epi64(_mm512_xor_si512(s, q[d]));
        hits = _mm512_mask_add_epi64(hits, _mm512_mask_cmple_epu64_mask(valid, h, threshold), hits, one);
      }
    }
  }
  return static_cast<uint64_t>(_mm512_reduce_add_epi64(hits));
}

uint64_t CountGroupPortable(const uint64_t* signatures, uint32_t words_per_signature,
                            uint32_t begin, uint32_t end, const uint64_t* queries, uint32_t count,
                            uint32_t tau) {
  uint64_t hits = 0;
  for (uint32_t e = begin; e < end; ++e) {
    const uint64_t* s = signatures + size_t{e} * words_per_signature;
    for (uint32_t d = 0; d < count; ++d) {
      const uint64_t* q = queries + size_t{d} * words_per_signature;
      uint32_t h = 0;
      for (uint32_t w = 0; w < words_per_signature; ++w) h += std::popcount(q[w] ^ s[w]);
      hits += h <= tau ? 1 : 0;
    }
  }
  return hits;
}

bool UseAvx512(uint32_t words_per_signature) {
  return words_per_signature == 1 && CpuHasAvx512Popcount();
}

}  // namespace

StatusOr<WorkFloor> WorkFloor::Create(const Model& model, uint32_t coarse_probes,
                                      uint32_t hamming_threshold) {
  WorkFloor floor;
  floor.model_ = &model;
  floor.coarse_probes_ = coarse_probes;
  floor.hamming_threshold_ = hamming_threshold;
  floor.words_per_signature_ = model.inverted_file().words_per_signature;
  QuantizerOptions options;
  options.coarse_probes = coarse_probes;
  CPFLOC_ASSIGN_OR_RETURN(Quantizer quantizer, Quantizer::Create(model.vocabulary(), options));
  floor.quantizer_ = std::make_shared<Quantizer>(std::move(quantizer));
  CPFLOC_ASSIGN_OR_RETURN(HammingEmbedder embedder, HammingEmbedder::Create(model.hamming_embedding()));
  floor.embedder_ = std::make_shared<HammingEmbedder>(std::move(embedder));
  const VocabularyView& v = model.vocabulary();
  const uint32_t probes = std::min(coarse_probes, v.num_coarse);
  const double dots = v.num_coarse + static_cast<double>(probes) * v.num_words / std::max(1u, v.num_coarse);
  floor.num_panels_ = static_cast<uint32_t>(std::ceil(dots / kInt8PanelWidth));
  floor.panels_.resize(size_t{floor.num_panels_} * kInt8PanelBytes);
  for (size_t i = 0; i < floor.panels_.size(); ++i) floor.panels_[i] = static_cast<int8_t>((i * 37) % 255 - 127);
  return floor;
}

const char* WorkFloor::quantization_kernel() const { return FastestInt8().name; }
const char* WorkFloor::matching_kernel() const {
  return UseAvx512(words_per_signature_) ? "avx512-vpopcntq" : "portable-popcount";
}

StatusOr<FloorQuery> WorkFloor::Prepare(const QueryView& query) const {
  const size_t n = query.num_features();
  std::vector<uint32_t> words(n);
  CPFLOC_RETURN_IF_ERROR(quantizer_->AssignBatch(query.descriptors, n, words));
  std::vector<uint64_t> signatures(n * words_per_signature_);
  CPFLOC_RETURN_IF_ERROR(embedder_->ComputeSignatures(words, query.descriptors, n, signatures));
  FloorQuery out;
  out.num_descriptors = n;
  out.descriptors.assign(query.descriptors.begin(), query.descriptors.begin() + n * 128);
  out.widened.assign(out.descriptors.begin(), out.descriptors.end());
  std::vector<uint32_t> order;
  for (uint32_t i = 0; i < n; ++i) {
    if (!IsZeroDescriptor(query.descriptors.data() + size_t{i} * 128)) order.push_back(i);
  }
  std::stable_sort(order.begin(), order.end(), [&](uint32_t a, uint32_t b) { return words[a] < words[b]; });
  const InvertedFileView& inverted_file = model_->inverted_file();
  for (size_t k = 0; k < order.size(); ++k) {
    const uint32_t word = words[order[k]];
    if (out.group_words.empty() || out.group_words.back() != word) {
      out.group_words.push_back(word);
      out.group_offsets.push_back(static_cast<uint32_t>(k));
      out.entries += inverted_file.end(word) - inverted_file.begin(word);
    }
    out.pairs += inverted_file.end(word) - inverted_file.begin(word);
    for (uint32_t w = 0; w < words_per_signature_; ++w) {
      out.signatures.push_back(signatures[size_t{order[k]} * words_per_signature_ + w]);
    }
  }
  out.group_offsets.push_back(static_cast<uint32_t>(order.size()));
  return out;
}

FloorTimes WorkFloor::Measure(const FloorQuery& query) const {
  FloorTimes times;
  // Quantization: every descriptor against the block of C + p W / C centroids.
  const Int8Kernels& kernels = FastestInt8();
  const size_t slots = size_t{num_panels_} * kInt8PanelWidth;
  std::vector<int32_t> dots(kInt8TileQueries * slots);
  Timer timer;
  int64_t checksum = 0;
  for (size_t i = 0; i < query.num_descriptors; i += kInt8TileQueries) {
    const int count = static_cast<int>(std::min<size_t>(kInt8TileQueries, query.num_descriptors - i));
    const uint8_t* rows[kInt8TileQueries];
    const int16_t* rows16[kInt8TileQueries];
    for (int q = 0; q < count; ++q) {
      rows[q] = query.descriptors.data() + (i + q) * 128;
      rows16[q] = query.widened.data() + (i + q) * 128;
    }
    kernels.dot_tile(rows, rows16, count, panels_.data(), static_cast<int>(num_panels_), dots.data(), slots);
    checksum += dots[0];
  }
  times.quantization_ms = timer.ElapsedMs();

  // Matching: each distinct word's list streamed once for all its descriptors.
  const InvertedFileView& inverted_file = model_->inverted_file();
  const uint64_t* signatures = inverted_file.entry_signatures.data();
  const bool avx512 = UseAvx512(words_per_signature_);
  timer.Restart();
  uint64_t hits = 0;
  for (size_t g = 0; g + 1 < query.group_offsets.size(); ++g) {
    const uint32_t word = query.group_words[g];
    const uint32_t first = query.group_offsets[g], count = query.group_offsets[g + 1] - first;
    const uint64_t* queries = query.signatures.data() + size_t{first} * words_per_signature_;
    hits += avx512 ? CountGroupAvx512(signatures, inverted_file.begin(word), inverted_file.end(word),
                                      queries, count, hamming_threshold_)
                   : CountGroupPortable(signatures, words_per_signature_, inverted_file.begin(word),
                                        inverted_file.end(word), queries, count, hamming_threshold_);
  }
  times.matching_ms = timer.ElapsedMs();
  times.hits = hits + static_cast<uint64_t>(checksum & 1);
  return times;
}

}  // namespace cpfloc::bench
