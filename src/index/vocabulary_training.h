// Training the visual vocabulary: two-level hierarchical k-means on RootSIFT descriptors
// (METHOD.md "vocabulary": K = 10,000 as 100 coarse cells x 100 words).
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "model/views.h"
#include "util/status.h"

namespace cpfloc {

struct ModelContent;

struct VocabularyTrainingOptions {
  uint32_t num_words = 10000;   // K of METHOD.md "vocabulary" (an upper bound on small maps)
  uint32_t num_coarse = 0;      // coarse cells; 0: round(sqrt(num_words)) (100 x 100 for 10k)
  int iterations = 25;          // Lloyd iterations per k-means (stops earlier on convergence)
  uint64_t seed = 20190101;     // everything (sampling, seeding) is deterministic by this seed
  size_t max_training_descriptors = 1'000'000;  // uniform random sample above this many
  int num_threads = 0;          // <= 0: hardware concurrency
  bool allow_simd = true;       // false forces the portable kernels (tests)
  // Beyond the paper, off by default: every centroid rounded to the uint8 grid of the
  // descriptors it averages (at most 0.5 per component), so a centroid could be stored in 128 B
  // instead of 512 and the quantizer's int8 pass is exact. Measured in docs/BENCHMARKS.md
  // ("Integer centroids").
  bool integer_centroids = false;

  Status Validate() const;
};

// Words of coarse cell c are [coarse_word_offsets[c], coarse_word_offsets[c+1]), as in
// ModelContent. Every cell has >= 1 word and every word had >= 1 training descriptor.
struct TrainedVocabulary {
  uint32_t num_words = 0;
  std::vector<float> coarse_centroids;        // num_coarse x 128
  std::vector<uint32_t> coarse_word_offsets;  // num_coarse + 1
  std::vector<float> word_centroids;          // num_words x 128

  uint32_t num_coarse() const {
    return coarse_word_offsets.empty() ? 0
                                       : static_cast<uint32_t>(coarse_word_offsets.size() - 1);
  }
  // A view into this object (valid while it lives and is not modified).
  VocabularyView view() const;
  // Moves the vocabulary fields into `model` (num_words, coarse_centroids, coarse_word_offsets,
  // word_centroids); leaves this object empty.
  void MoveInto(ModelContent& model);
};

// Trains on `count` descriptors (count x 128 uint8, row-major). The word count is
// options.num_words unless the data is too small: each coarse cell gets an even share of the
// words, capped by the distinct descriptors it holds, and words left without training
// descriptors are dropped; TrainedVocabulary::num_words reports the result.
// Errors: invalid options, count == 0, descriptors shorter than count x 128, count >= 2^32.
StatusOr<TrainedVocabulary> TrainVocabulary(std::span<const uint8_t> descriptors, size_t count,
                                            const VocabularyTrainingOptions& options);

// Words given to each of `num_cells` coarse cells before the per-cell cap: num_words spread
// evenly, the first num_words % num_cells cells getting one more.
std::vector<uint32_t> EvenWordShares(uint32_t num_words, uint32_t num_cells);

}  // namespace cpfloc
