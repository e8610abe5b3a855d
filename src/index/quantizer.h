// Nearest visual word of RootSIFT descriptors over a two-level vocabulary (METHOD.md online
// step 1): the `coarse_probes` nearest coarse cells, then the nearest word among their words.
// Squared L2 through dot products with precomputed centroid norms. The default integer search
// scores uint8 descriptors against centroids rounded to int8 (AVX-512 VNNI / AVX2 / portable,
// identical results), then re-ranks the few candidates the rounding could reorder with 1/128
// precision (int8_centroids.h); or, without the bound, scores every centroid at 1/128 precision
// with a second int8 pass; or, on centroids that are all integers (a vocabulary trained with
// integer centroids), decides in the int8 pass alone, whose scores are then exact (the same
// words every way). The float search is the reference they are compared against.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "index/centroid_panels.h"
#include "index/int8_centroids.h"
#include "model/views.h"
#include "util/status.h"

namespace cpfloc {

enum class QuantizerKernel {
  kAuto,            // int8, the fastest the CPU has (float if a centroid is outside [0, 255])
  kFloatPortable,   // float reference, portable
  kFloatAvx2,       // float reference, AVX2/FMA
  kInt8Portable,    // integer search, portable
  kInt8Avx2,        // integer search, AVX2
  kInt8Avx512Vnni,  // integer search, AVX-512 BW + VNNI
};
const char* QuantizerKernelName(QuantizerKernel kernel);

// How the integer search re-ranks by the 1/128-precision score F (speed only: the same words
// every way, int8_centroids.h); no effect on the float search.
enum class Int8Search {
  kConfigured,  // AssignBatch: QuantizerOptions::int8_search
  kCandidates,  // one low_dot per candidate the bound leaves, query by query (the search before
                // issue 16's quantization work)
  kFusedRow,    // the same, the words' row selection in one AVX-512 call (select_row) inline,
                // the coarse row's second smallest first-pass score straight from the row
  kAllPanels,   // a second int8 pass over every panel, argmin fused into the AVX-512 tile; no bound
  kIntegral,    // centroids that are all integers (--integer-centroids): one int8 pass, exact
                // integer scores, the selection fused into the AVX-512 tile; any other centroid
                // set (coarse or words) is searched as kFusedRow
};
const char* Int8SearchName(Int8Search search);

struct QuantizerOptions {
  // Coarse cells searched per descriptor. 2 finds the exact nearest word for ~90% of real
  // RootSIFT descriptors at 100 x 100 words (recall table in bench/index/quantizer_bench.cc);
  // >= num_coarse is exhaustive (exact).
  uint32_t coarse_probes = 2;
  bool allow_simd = true;  // false forces the portable kernels (tests, comparisons)
  // kAuto picks the best available (portable only when !allow_simd); an explicit kernel the CPU
  // or the vocabulary cannot run makes Create fail.
  QuantizerKernel kernel = QuantizerKernel::kAuto;
  // Integer search only, speed only (AssignBatch can override it per call).
  Int8Search int8_search = Int8Search::kIntegral;
  // Descriptors grouped by probed cell per block; 0 = automatic (float search and kCandidates:
  // 1024, enough that every probed cell gets several full register tiles, few enough that the
  // float rows stay in L2; the other integer searches 8192, their rows being 128 B).
  uint32_t block_descriptors = 0;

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
  // Integer search.
  std::vector<int16_t> widened;
  std::vector<index_internal::Int8Query> int8_queries;
  std::vector<uint32_t> query_ids;
  std::vector<double> probe_score;
  std::vector<double> cell_best_fine;
  std::vector<double> pair_fine;
  index_internal::Int8SearchScratch int8;
};

class Quantizer {
 public:
  // Copies the centroids into the kernels' layout (int8: about 440 B per word with the low
  // values, 190 B for integer centroids, at 100 words per cell, QuantizerTest.
  // IntegralCentroidsHoldNoLowValues; float: about 5 MB at 10k words),
  // so the view need not outlive the quantizer. Errors name the inconsistent field of the view.
  static StatusOr<Quantizer> Create(const VocabularyView& vocabulary,
                                    const QuantizerOptions& options = {});

  uint32_t num_words() const { return num_words_; }
  uint32_t num_coarse() const { return num_coarse_; }
  // Effective probes: min(options.coarse_probes, num_coarse).
  uint32_t coarse_probes() const { return probes_; }
  Int8Search int8_search() const { return int8_search_; }
  // Whether kIntegral applies to the coarse centroids / the words (int8 kernels only).
  bool coarse_integral() const { return int8_kernels_ != nullptr && coarse_int8_.integral(); }
  bool words_integral() const { return int8_kernels_ != nullptr && words_int8_.integral(); }
  bool uses_simd() const;
  QuantizerKernel kernel() const { return kernel_; }

  // Nearest word among the probed cells (ties: the lower word id within a cell, the first probed
  // cell across cells). Thread-safe.
  uint32_t Assign(const uint8_t* descriptor) const;
  // words_out[i] = Assign(descriptors + 128 i) for i < count. Fails only on short spans.
  // coarse_probes > 0 searches that many cells (at most num_coarse) instead of the configured
  // count, and `search` other than kConfigured picks the integer search, for this call only.
  Status AssignBatch(std::span<const uint8_t> descriptors, size_t count,
                     std::span<uint32_t> words_out, QuantizerScratch* scratch = nullptr,
                     uint32_t coarse_probes = 0,
                     Int8Search search = Int8Search::kConfigured) const;

 private:
  Quantizer() = default;
  // One block of at most kBlock descriptors.
  void AssignBlock(const uint8_t* descriptors, size_t count, uint32_t probes,
                   uint32_t* words_out, QuantizerScratch& scratch) const;
  void AssignBlockInt8(const uint8_t* descriptors, size_t count, uint32_t probes,
                       Int8Search search, uint32_t* words_out, QuantizerScratch& scratch) const;
  // Groups the (descriptor, probe rank) pairs of s.probes by cell into s.cell_offsets /
  // s.cell_queries (descriptors in block order within a cell).
  void GroupPairsByCell(size_t count, uint32_t probes, QuantizerScratch& s) const;

  uint32_t num_words_ = 0;
  uint32_t probes_ = 1;
  uint32_t num_coarse_ = 0;
  QuantizerKernel kernel_ = QuantizerKernel::kAuto;
  Int8Search int8_search_ = Int8Search::kFusedRow;
  uint32_t block_descriptors_ = 0;  // 0: automatic
  // Float search (kernels_ non-null) or integer search (int8_kernels_ non-null).
  const index_internal::Kernels* kernels_ = nullptr;
  const index_internal::Int8Kernels* int8_kernels_ = nullptr;
  index_internal::CentroidPanels coarse_;  // one group: all coarse centroids
  index_internal::CentroidPanels words_;   // group c: the words of coarse cell c
  index_internal::Int8Centroids coarse_int8_;
  index_internal::Int8Centroids words_int8_;
};

}  // namespace cpfloc
