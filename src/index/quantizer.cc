#include "index/quantizer.h"

#include <algorithm>
#include <cmath>
#include <string>

namespace cpfloc {

using index_internal::kDim;
using index_internal::kMaxTileQueries;

namespace {

// words_out[i] = the word of descriptor i's best-scored probe (ties: the better-ranked cell);
// words / scores hold `probes` entries per descriptor in probe-rank order.
template <typename Score>
void PickBestOverProbes(const uint32_t* words, const Score* scores, size_t count, uint32_t probes,
                        uint32_t* words_out) {
  for (size_t i = 0; i < count; ++i) {
    const uint32_t* word = words + i * probes;
    const Score* score = scores + i * probes;
    uint32_t best = 0;
    for (uint32_t r = 1; r < probes; ++r) {
      if (score[r] < score[best]) best = r;
    }
    words_out[i] = word[best];
  }
}

// Descriptors per block: enough that each probed cell collects several queries (full register
// tiles), few enough that their float rows (512 B each) stay in L2.
constexpr size_t kBlock = 1024;
// The integer search holds 128 B per descriptor (+ 256 B widened for AVX2), so a larger block
// fits in L2 too, and each probed cell's panels are read once for 8x more descriptors (-5 % in
// bench/index/quantizer_bench.cc); the search before issue 16's work kept 1024.
constexpr size_t kInt8Block = 8192;
}  // namespace

Status QuantizerOptions::Validate() const {
  if (int8_search == Int8Search::kConfigured) {
    return InvalidArgumentError(
        "QuantizerOptions.int8_search is kConfigured; must be kCandidates, kFusedRow, "
        "kAllPanels or kIntegral");
  }
  if (block_descriptors > (1u << 20)) {
    return InvalidArgumentError("QuantizerOptions.block_descriptors is " +
                                std::to_string(block_descriptors) + "; must be <= 1048576");
  }
  if (coarse_probes == 0 || coarse_probes > 65535) {
    return InvalidArgumentError("QuantizerOptions.coarse_probes is " +
                                std::to_string(coarse_probes) + "; must be in [1, 65535]");
  }
  return Status::Ok();
}

StatusOr<Quantizer> Quantizer::Create(const VocabularyView& vocabulary,
                                      const QuantizerOptions& options) {
  CPFLOC_RETURN_IF_ERROR(options.Validate());
  // Centroids stored as uint8 (format v3) are copied to floats for the layouts below, which copy
  // them again: the copies live only here.
  std::vector<float> coarse_copy, word_copy;
  std::span<const float> coarse_centroids = vocabulary.coarse_centroids;
  std::span<const float> word_centroids = vocabulary.word_centroids;
  if (!vocabulary.coarse_centroids8.empty()) {
    coarse_copy = vocabulary.CoarseCentroidsAsFloat();
    coarse_centroids = coarse_copy;
  }
  if (!vocabulary.word_centroids8.empty()) {
    word_copy = vocabulary.WordCentroidsAsFloat();
    word_centroids = word_copy;
  }
  const uint32_t num_coarse = vocabulary.num_coarse;
  if (num_coarse == 0) return InvalidArgumentError("vocabulary: num_coarse is 0; must be >= 1");
  if (coarse_centroids.size() != static_cast<size_t>(num_coarse) * kDim) {
    return InvalidArgumentError("vocabulary: coarse_centroids holds " +
                                std::to_string(coarse_centroids.size()) +
                                " floats; num_coarse " + std::to_string(num_coarse) + " x 128 = " +
                                std::to_string(static_cast<size_t>(num_coarse) * kDim));
  }
  if (word_centroids.size() != static_cast<size_t>(vocabulary.num_words) * kDim) {
    return InvalidArgumentError("vocabulary: word_centroids holds " +
                                std::to_string(word_centroids.size()) +
                                " floats; num_words " + std::to_string(vocabulary.num_words) +
                                " x 128 = " +
                                std::to_string(static_cast<size_t>(vocabulary.num_words) * kDim));
  }
  const auto& offsets = vocabulary.coarse_word_offsets;
  if (offsets.size() != static_cast<size_t>(num_coarse) + 1) {
    return InvalidArgumentError("vocabulary: coarse_word_offsets has " +
                                std::to_string(offsets.size()) + " entries; expected num_coarse + 1 = " +
                                std::to_string(num_coarse + 1));
  }
  if (offsets[0] != 0 || offsets[num_coarse] != vocabulary.num_words) {
    return InvalidArgumentError("vocabulary: coarse_word_offsets must run from 0 to num_words (" +
                                std::to_string(vocabulary.num_words) + "); got " +
                                std::to_string(offsets[0]) + " .. " +
                                std::to_string(offsets[num_coarse]));
  }
  for (uint32_t c = 0; c < num_coarse; ++c) {
    if (offsets[c + 1] <= offsets[c]) {
      return InvalidArgumentError("vocabulary: coarse cell " + std::to_string(c) +
                                  " has no words (coarse_word_offsets " +
                                  std::to_string(offsets[c]) + " -> " +
                                  std::to_string(offsets[c + 1]) + "); every cell needs >= 1");
    }
  }
  using index_internal::Int8Centroids;
  const bool fits_int8 = Int8Centroids::CentroidsFitInt8(coarse_centroids) &&
                         Int8Centroids::CentroidsFitInt8(word_centroids);
  QuantizerKernel kernel = options.kernel;
  if (kernel == QuantizerKernel::kAuto) {
    if (!fits_int8) {
      kernel = options.allow_simd && index_internal::Avx2Kernels() != nullptr
                   ? QuantizerKernel::kFloatAvx2
                   : QuantizerKernel::kFloatPortable;
    } else if (!options.allow_simd) {
      kernel = QuantizerKernel::kInt8Portable;
    } else if (index_internal::Avx512VnniInt8Kernels() != nullptr) {
      kernel = QuantizerKernel::kInt8Avx512Vnni;
    } else if (index_internal::Avx2Int8Kernels() != nullptr) {
      kernel = QuantizerKernel::kInt8Avx2;
    } else {
      kernel = QuantizerKernel::kInt8Portable;
    }
  }
  Quantizer quantizer;
  quantizer.num_words_ = vocabulary.num_words;
  quantizer.num_coarse_ = num_coarse;
  quantizer.probes_ = std::min(options.coarse_probes, num_coarse);
  quantizer.kernel_ = kernel;
  quantizer.int8_search_ = options.int8_search;
  quantizer.block_descriptors_ = options.block_descriptors;
  switch (kernel) {
    case QuantizerKernel::kFloatPortable:
      quantizer.kernels_ = &index_internal::PortableKernels();
      break;
    case QuantizerKernel::kFloatAvx2: quantizer.kernels_ = index_internal::Avx2Kernels(); break;
    case QuantizerKernel::kInt8Portable:
      quantizer.int8_kernels_ = &index_internal::PortableInt8Kernels();
      break;
    case QuantizerKernel::kInt8Avx2:
      quantizer.int8_kernels_ = index_internal::Avx2Int8Kernels();
      break;
    case QuantizerKernel::kInt8Avx512Vnni:
      quantizer.int8_kernels_ = index_internal::Avx512VnniInt8Kernels();
      break;
    case QuantizerKernel::kAuto: break;
  }
  if (quantizer.kernels_ == nullptr && quantizer.int8_kernels_ == nullptr) {
    return InvalidArgumentError(std::string("QuantizerOptions.kernel is ") +
                                QuantizerKernelName(kernel) +
                                "; this CPU lacks its instructions");
  }
  if (quantizer.int8_kernels_ != nullptr && !fits_int8) {
    return InvalidArgumentError(std::string("QuantizerOptions.kernel is ") +
                                QuantizerKernelName(kernel) +
                                "; it needs every centroid component finite and in [0, 255]");
  }
  const uint32_t all_coarse[2] = {0, num_coarse};
  if (quantizer.kernels_ != nullptr) {
    quantizer.coarse_ = index_internal::CentroidPanels(coarse_centroids, all_coarse);
    quantizer.words_ = index_internal::CentroidPanels(word_centroids, offsets);
  } else {
    quantizer.coarse_int8_ = Int8Centroids(coarse_centroids, all_coarse);
    quantizer.words_int8_ = Int8Centroids(word_centroids, offsets);
  }
  return quantizer;
}

bool Quantizer::uses_simd() const {
  return kernels_ != nullptr ? kernels_->simd : int8_kernels_->simd;
}

const char* Int8SearchName(Int8Search search) {
  switch (search) {
    case Int8Search::kConfigured: return "configured";
    case Int8Search::kCandidates: return "candidates";
    case Int8Search::kFusedRow: return "fused-row";
    case Int8Search::kAllPanels: return "all-panels";
    case Int8Search::kIntegral: return "integral";
  }
  return "unknown";
}

const char* QuantizerKernelName(QuantizerKernel kernel) {
  switch (kernel) {
    case QuantizerKernel::kAuto: return "auto";
    case QuantizerKernel::kFloatPortable: return "float-portable";
    case QuantizerKernel::kFloatAvx2: return "float-avx2";
    case QuantizerKernel::kInt8Portable: return "int8-portable";
    case QuantizerKernel::kInt8Avx2: return "int8-avx2";
    case QuantizerKernel::kInt8Avx512Vnni: return "int8-avx512vnni";
  }
  return "unknown";
}

uint32_t Quantizer::Assign(const uint8_t* descriptor) const {
  // One scratch per thread: no allocation per call after the first.
  thread_local QuantizerScratch scratch;
  uint32_t word = 0;
  if (int8_kernels_ != nullptr) {
    AssignBlockInt8(descriptor, 1, probes_, int8_search_, &word, scratch);
  } else {
    AssignBlock(descriptor, 1, probes_, &word, scratch);
  }
  return word;
}

Status Quantizer::AssignBatch(std::span<const uint8_t> descriptors, size_t count,
                              std::span<uint32_t> words_out, QuantizerScratch* scratch,
                              uint32_t coarse_probes, Int8Search search) const {
  if (descriptors.size() / kDim < count) {
    return InvalidArgumentError("AssignBatch: descriptors hold " +
                                std::to_string(descriptors.size()) + " bytes; " +
                                std::to_string(count) + " descriptors need " +
                                std::to_string(count * kDim));
  }
  if (words_out.size() < count) {
    return InvalidArgumentError("AssignBatch: words_out holds " + std::to_string(words_out.size()) +
                                " entries; count is " + std::to_string(count));
  }
  const uint32_t probes = coarse_probes == 0 ? probes_ : std::min(coarse_probes, num_coarse_);
  QuantizerScratch local;
  QuantizerScratch& s = scratch != nullptr ? *scratch : local;
  if (search == Int8Search::kConfigured) search = int8_search_;
  const size_t block = block_descriptors_ != 0 ? block_descriptors_
                       : int8_kernels_ != nullptr && search != Int8Search::kCandidates
                           ? kInt8Block
                           : kBlock;
  for (size_t begin = 0; begin < count; begin += block) {
    const size_t n = std::min(block, count - begin);
    if (int8_kernels_ != nullptr) {
      AssignBlockInt8(descriptors.data() + begin * kDim, n, probes, search,
                      words_out.data() + begin, s);
    } else {
      AssignBlock(descriptors.data() + begin * kDim, n, probes, words_out.data() + begin, s);
    }
  }
  return Status::Ok();
}

void Quantizer::GroupPairsByCell(size_t count, uint32_t probes, QuantizerScratch& s) const {
  // Each cell's words are then scored for many descriptors at once (full register tiles).
  const uint32_t num_coarse = num_coarse_;
  const size_t pairs = count * probes;
  s.cell_offsets.assign(num_coarse + 1, 0);
  for (size_t k = 0; k < pairs; ++k) ++s.cell_offsets[s.probes[k] + 1];
  for (uint32_t c = 0; c < num_coarse; ++c) s.cell_offsets[c + 1] += s.cell_offsets[c];
  s.cell_queries.resize(pairs);
  // cell_best serves as the fill cursor here; its real use comes later.
  s.cell_best.assign(s.cell_offsets.begin(), s.cell_offsets.end() - 1);
  for (size_t k = 0; k < pairs; ++k) {
    s.cell_queries[s.cell_best[s.probes[k]]++] = static_cast<uint32_t>(k);
  }
}

void Quantizer::AssignBlockInt8(const uint8_t* descriptors, size_t count, uint32_t probes,
                                Int8Search search, uint32_t* words_out,
                                QuantizerScratch& s) const {
  const index_internal::Int8Kernels& kernels = *int8_kernels_;
  const bool widen = kernels.reads_queries16;
  s.widened.resize(widen ? count * kDim : 0);
  s.int8_queries.resize(count);
  s.query_ids.resize(count);
  for (size_t i = 0; i < count; ++i) {
    index_internal::PrepareInt8Query(descriptors + i * kDim,
                                     widen ? s.widened.data() + i * kDim : nullptr,
                                     &s.int8_queries[i]);
    s.query_ids[i] = static_cast<uint32_t>(i);
  }

  // Every search returns the k smallest 1/128-precision scores (int8_centroids.h).
  auto nearest = [&](const index_internal::Int8Centroids& centroids, uint32_t group,
                     const uint32_t* ids, size_t num_ids, uint32_t k, uint32_t* best,
                     double* best_score) {
    if (search == Int8Search::kIntegral && centroids.integral()) {
      index_internal::NearestKInGroupIntegral(kernels, centroids, group, s.int8_queries.data(),
                                              ids, num_ids, k, best, best_score, s.int8);
    } else if (search == Int8Search::kAllPanels) {
      index_internal::NearestKInGroupExact(kernels, centroids, group, s.int8_queries.data(), ids,
                                           num_ids, k, best, best_score, s.int8);
    } else {
      index_internal::NearestKInGroup(kernels, centroids, group, s.int8_queries.data(), ids,
                                      num_ids, k, best, best_score, s.int8,
                                      search == Int8Search::kCandidates
                                          ? index_internal::Int8Rerank::kSeparateCalls
                                          : index_internal::Int8Rerank::kFusedRow);
    }
  };

  // Coarse stage: the `probes` best cells of each descriptor, best first.
  s.probes.resize(count * probes);
  s.probe_score.resize(count * probes);
  nearest(coarse_int8_, 0, s.query_ids.data(), count, probes, s.probes.data(),
          s.probe_score.data());

  GroupPairsByCell(count, probes, s);

  // Word stage, cell by cell; query ids are the pair index / probes.
  const size_t pairs = count * probes;
  s.cell_best.resize(pairs);
  s.cell_best_fine.resize(pairs);
  s.query_ids.resize(pairs);
  for (size_t k = 0; k < pairs; ++k) s.query_ids[k] = s.cell_queries[k] / probes;
  for (uint32_t c = 0; c < num_coarse_; ++c) {
    const uint32_t begin = s.cell_offsets[c], end = s.cell_offsets[c + 1];
    if (begin == end) continue;
    nearest(words_int8_, c, s.query_ids.data() + begin, end - begin, 1,
            s.cell_best.data() + begin, s.cell_best_fine.data() + begin);
  }

  // Back to (descriptor, probe rank) order; the best over the probes (ties: better-ranked cell).
  s.pair_word.resize(pairs);
  s.pair_fine.resize(pairs);
  for (size_t k = 0; k < pairs; ++k) {
    const uint32_t pair = s.cell_queries[k];
    s.pair_word[pair] = words_int8_.group_first(s.probes[pair]) + s.cell_best[k];
    s.pair_fine[pair] = s.cell_best_fine[k];
  }
  PickBestOverProbes(s.pair_word.data(), s.pair_fine.data(), count, probes, words_out);
}

void Quantizer::AssignBlock(const uint8_t* descriptors, size_t count, uint32_t probes,
                            uint32_t* words_out, QuantizerScratch& s) const {
  const uint32_t num_coarse = num_coarse_;
  const uint32_t coarse_slots = coarse_.group_num_panels(0) * index_internal::kPanelWidth;

  s.rows.resize(count * kDim);
  s.row_pointers.resize(count);
  for (size_t i = 0; i < count; ++i) {
    index_internal::DescriptorToFloat(descriptors + i * kDim, s.rows.data() + i * kDim);
    s.row_pointers[i] = s.rows.data() + i * kDim;
  }

  // Coarse stage: the `probes` best cells of each descriptor, best first.
  s.probes.resize(count * probes);
  s.score_rows.resize(static_cast<size_t>(kMaxTileQueries) *
                      std::max(coarse_slots, words_.max_group_slots()));
  for (size_t i = 0; i < count; i += kMaxTileQueries) {
    const int n = static_cast<int>(std::min<size_t>(kMaxTileQueries, count - i));
    kernels_->score_tile(s.row_pointers.data() + i, n, coarse_.group_panels(0),
                         static_cast<int>(coarse_.group_num_panels(0)), coarse_.group_norms(0),
                         -2.0f, s.score_rows.data(), coarse_slots);
    for (int q = 0; q < n; ++q) {
      const float* row = s.score_rows.data() + static_cast<size_t>(q) * coarse_slots;
      uint32_t* best = s.probes.data() + (i + q) * probes;
      if (probes == 1) {
        best[0] = kernels_->arg_min(row, coarse_slots);
        continue;
      }
      // Insertion into a sorted list of `probes` (small): stable, so ties keep the lower cell.
      uint32_t filled = 0;
      for (uint32_t c = 0; c < num_coarse; ++c) {
        const float v = row[c];
        if (filled == probes && !(v < row[best[probes - 1]])) continue;
        uint32_t pos = filled < probes ? filled++ : probes - 1;
        while (pos > 0 && v < row[best[pos - 1]]) {
          best[pos] = best[pos - 1];
          --pos;
        }
        best[pos] = c;
      }
    }
  }

  GroupPairsByCell(count, probes, s);

  s.cell_rows.resize(count * probes);
  s.cell_best.resize(count * probes);
  s.cell_best_score.resize(count * probes);
  for (uint32_t c = 0; c < num_coarse; ++c) {
    const uint32_t begin = s.cell_offsets[c], end = s.cell_offsets[c + 1];
    if (begin == end) continue;
    for (uint32_t k = begin; k < end; ++k) {
      s.cell_rows[k] = s.row_pointers[s.cell_queries[k] / probes];
    }
    index_internal::NearestInGroup(*kernels_, words_, c, s.cell_rows.data() + begin, end - begin,
                                   s.cell_best.data() + begin, s.cell_best_score.data() + begin,
                                   s.score_rows.data());
  }

  // Back from cell order to (descriptor, probe rank) order, then the best over the probes
  // (ties: the better-ranked cell).
  s.pair_word.resize(count * probes);
  s.pair_score.resize(count * probes);
  for (size_t k = 0; k < count * probes; ++k) {
    const uint32_t pair = s.cell_queries[k];
    s.pair_word[pair] = words_.group_first(s.probes[pair]) + s.cell_best[k];
    s.pair_score[pair] = s.cell_best_score[k];
  }
  PickBestOverProbes(s.pair_word.data(), s.pair_score.data(), count, probes, words_out);
}

}  // namespace cpfloc
