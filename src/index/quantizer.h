// Nearest visual word of RootSIFT descriptors over a two-level vocabulary (METHOD.md online
// step 1): the `coarse_probes` nearest coarse cells, then the nearest word among their words.
// Squared L2 through dot products with precomputed centroid norms, AVX2/FMA when available.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "index/centroid_panels.h"
#include "model/views.h"
#include "util/status.h"

namespace cpfloc {

struct QuantizerOptions {
  // Coarse cells searched per descriptor. 2 finds the exact nearest word for ~90% of real
  // RootSIFT descriptors at 100 x 100 words (recall table in bench/index/quantizer_bench.cc);
  // >= num_coarse is exhaustive (exact).
  uint32_t coarse_probes = 2;
  bool allow_simd = true;  // false forces the portable kernels (tests, comparisons)

  Status Validate() const;
};

// Reusable buffers for AssignBatch; one per thread.
struct QuantizerScratch {
  std::vector<float> rows;
  std::vector<const float*> row_pointers;
  std::vector<float> score_rows;
  std::vector<uint32_t> probes;
  std::vector<uint32_t> cell_offsets;
  std::vector<uint32_t> cell_queries;
  std::vector<const float*> cell_rows;
  std::vector<uint32_t> cell_best;
  std::vector<float> cell_best_score;
  std::vector<uint32_t> pair_word;
  std::vector<float> pair_score;
};

class Quantizer {
 public:
  // Copies the centroids into the kernels' layout (about 5 MB at 10k words), so the view need not
  // outlive the quantizer. Errors name the inconsistent field of the view.
  static StatusOr<Quantizer> Create(const VocabularyView& vocabulary,
                                    const QuantizerOptions& options = {});

  uint32_t num_words() const { return num_words_; }
  uint32_t num_coarse() const { return coarse_.group_size(0); }
  // Effective probes: min(options.coarse_probes, num_coarse).
  uint32_t coarse_probes() const { return probes_; }
  bool uses_simd() const { return kernels_->simd; }

  // Nearest word among the probed cells (ties: the lower word id within a cell, the first probed
  // cell across cells). Thread-safe.
  uint32_t Assign(const uint8_t* descriptor) const;
  // words_out[i] = Assign(descriptors + 128 i) for i < count. Fails only on short spans.
  Status AssignBatch(std::span<const uint8_t> descriptors, size_t count,
                     std::span<uint32_t> words_out, QuantizerScratch* scratch = nullptr) const;

 private:
  Quantizer() = default;
  // One block of at most kBlock descriptors.
  void AssignBlock(const uint8_t* descriptors, size_t count, uint32_t* words_out,
                   QuantizerScratch& scratch) const;

  uint32_t num_words_ = 0;
  uint32_t probes_ = 1;
  const index_internal::Kernels* kernels_ = nullptr;
  index_internal::CentroidPanels coarse_;  // one group: all coarse centroids
  index_internal::CentroidPanels words_;   // group c: the words of coarse cell c
};

}  // namespace cpfloc
