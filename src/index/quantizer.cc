#include "index/quantizer.h"

#include <algorithm>
#include <cmath>
#include <string>

namespace cpfloc {

using index_internal::kDim;
using index_internal::kMaxTileQueries;

namespace {
// Descriptors per block: enough that each probed cell collects several queries (full register
// tiles), few enough that their float rows (512 B each) stay in L2.
constexpr size_t kBlock = 1024;
}  // namespace

Status QuantizerOptions::Validate() const {
  if (coarse_probes == 0 || coarse_probes > 65535) {
    return InvalidArgumentError("QuantizerOptions.coarse_probes is " +
                                std::to_string(coarse_probes) + "; must be in [1, 65535]");
  }
  return Status::Ok();
}

StatusOr<Quantizer> Quantizer::Create(const VocabularyView& vocabulary,
                                      const QuantizerOptions& options) {
  CPFLOC_RETURN_IF_ERROR(options.Validate());
  const uint32_t num_coarse = vocabulary.num_coarse;
  if (num_coarse == 0) return InvalidArgumentError("vocabulary: num_coarse is 0; must be >= 1");
  if (vocabulary.coarse_centroids.size() != static_cast<size_t>(num_coarse) * kDim) {
    return InvalidArgumentError("vocabulary: coarse_centroids holds " +
                                std::to_string(vocabulary.coarse_centroids.size()) +
                                " floats; num_coarse " + std::to_string(num_coarse) + " x 128 = " +
                                std::to_string(static_cast<size_t>(num_coarse) * kDim));
  }
  if (vocabulary.word_centroids.size() != static_cast<size_t>(vocabulary.num_words) * kDim) {
    return InvalidArgumentError("vocabulary: word_centroids holds " +
                                std::to_string(vocabulary.word_centroids.size()) +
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
  Quantizer quantizer;
  quantizer.num_words_ = vocabulary.num_words;
  quantizer.probes_ = std::min(options.coarse_probes, num_coarse);
  quantizer.kernels_ = &index_internal::SelectKernels(options.allow_simd);
  const uint32_t all_coarse[2] = {0, num_coarse};
  quantizer.coarse_ = index_internal::CentroidPanels(vocabulary.coarse_centroids, all_coarse);
  quantizer.words_ = index_internal::CentroidPanels(vocabulary.word_centroids, offsets);
  return quantizer;
}

uint32_t Quantizer::Assign(const uint8_t* descriptor) const {
  QuantizerScratch scratch;
  uint32_t word = 0;
  AssignBlock(descriptor, 1, &word, scratch);
  return word;
}

Status Quantizer::AssignBatch(std::span<const uint8_t> descriptors, size_t count,
                              std::span<uint32_t> words_out, QuantizerScratch* scratch) const {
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
  QuantizerScratch local;
  QuantizerScratch& s = scratch != nullptr ? *scratch : local;
  for (size_t begin = 0; begin < count; begin += kBlock) {
    const size_t n = std::min(kBlock, count - begin);
    AssignBlock(descriptors.data() + begin * kDim, n, words_out.data() + begin, s);
  }
  return Status::Ok();
}

void Quantizer::AssignBlock(const uint8_t* descriptors, size_t count, uint32_t* words_out,
                           QuantizerScratch& s) const {
  const uint32_t num_coarse = coarse_.group_size(0);
  const uint32_t coarse_slots = coarse_.group_num_panels(0) * index_internal::kPanelWidth;
  const uint32_t probes = probes_;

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

  // Group (descriptor, cell) pairs by cell so each cell's words are scored for many descriptors
  // at once. Within a cell the descriptors stay in block order (deterministic).
  s.cell_offsets.assign(num_coarse + 1, 0);
  for (size_t k = 0; k < count * probes; ++k) ++s.cell_offsets[s.probes[k] + 1];
  for (uint32_t c = 0; c < num_coarse; ++c) s.cell_offsets[c + 1] += s.cell_offsets[c];
  s.cell_queries.resize(count * probes);
  {
    // Uses cell_best as the fill cursor before its real use below.
    s.cell_best.assign(s.cell_offsets.begin(), s.cell_offsets.end() - 1);
    for (size_t k = 0; k < count * probes; ++k) {
      s.cell_queries[s.cell_best[s.probes[k]]++] = static_cast<uint32_t>(k);
    }
  }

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
  for (size_t i = 0; i < count; ++i) {
    const uint32_t* word = s.pair_word.data() + i * probes;
    const float* score = s.pair_score.data() + i * probes;
    uint32_t best = 0;
    for (uint32_t r = 1; r < probes; ++r) {
      if (score[r] < score[best]) best = r;
    }
    words_out[i] = word[best];
  }
}

}  // namespace cpfloc
