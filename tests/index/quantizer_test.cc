#include "index/quantizer.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>
#include <vector>

#include "index/test_data.h"
#include "index/vocabulary_training.h"
#include "test_support/datasets.h"
#include "util/progress.h"

namespace cpfloc {
namespace {

using testing::BruteForceNearestWord;
using testing::DistanceTolerance;
using testing::ExactSquaredDistance;

// A random vocabulary with uneven cells (sizes 1..20, not multiples of 8).
// cells_of: every cell has this many words (0: 1-20 at random).
TrainedVocabulary RandomVocabulary(uint32_t num_coarse, std::mt19937& rng, int cells_of = 0) {
  std::uniform_int_distribution<int> value(0, 255), cell_size(1, 20);
  TrainedVocabulary v;
  v.coarse_word_offsets.push_back(0);
  for (uint32_t c = 0; c < num_coarse; ++c) {
    for (int d = 0; d < 128; ++d) v.coarse_centroids.push_back(static_cast<float>(value(rng)));
    const int n = cells_of > 0 ? cells_of : cell_size(rng);
    for (int i = 0; i < n * 128; ++i) v.word_centroids.push_back(value(rng) * 0.5f + 30.0f);
    v.coarse_word_offsets.push_back(v.coarse_word_offsets.back() + n);
  }
  v.num_words = v.coarse_word_offsets.back();
  return v;
}

// The same vocabulary with every centroid rounded to an integer (integer_centroids).
TrainedVocabulary Rounded(TrainedVocabulary v) {
  for (float& c : v.coarse_centroids) c = std::nearbyint(c);
  for (float& c : v.word_centroids) c = std::nearbyint(c);
  return v;
}

std::vector<uint8_t> RandomDescriptors(size_t n, std::mt19937& rng) {
  std::uniform_int_distribution<int> value(0, 255);
  std::vector<uint8_t> out(n * 128);
  for (uint8_t& b : out) b = static_cast<uint8_t>(value(rng));
  return out;
}

TEST(QuantizerTest, AllProbesEqualsBruteForce) {
  std::mt19937 rng(5);
  const TrainedVocabulary vocabulary = RandomVocabulary(13, rng);
  const std::vector<uint8_t> queries = RandomDescriptors(777, rng);
  for (const bool simd : {true, false}) {
    QuantizerOptions options;
    options.coarse_probes = 13;
    options.allow_simd = simd;
    auto quantizer = Quantizer::Create(vocabulary.view(), options);
    ASSERT_TRUE(quantizer.ok()) << quantizer.status().ToString();
    std::vector<uint32_t> words(777);
    ASSERT_TRUE(quantizer->AssignBatch(queries, 777, words).ok());
    int identical = 0;
    for (size_t i = 0; i < 777; ++i) {
      const uint8_t* q = queries.data() + i * 128;
      double best_distance = 0;
      const uint32_t best = BruteForceNearestWord(vocabulary.view(), q, &best_distance);
      const float* chosen = vocabulary.word_centroids.data() + words[i] * 128;
      // The chosen word is a nearest word up to float rounding of the score.
      EXPECT_LE(ExactSquaredDistance(q, chosen), best_distance + DistanceTolerance(q, chosen));
      identical += words[i] == best;
      EXPECT_EQ(quantizer->Assign(q), words[i]) << "single and batch paths differ";
    }
    EXPECT_GE(identical, 770) << "near-ties aside, the words are the brute-force ones";
  }
}

TEST(QuantizerTest, OneProbeSearchesTheNearestCell) {
  std::mt19937 rng(6);
  const TrainedVocabulary vocabulary = RandomVocabulary(9, rng);
  const std::vector<uint8_t> queries = RandomDescriptors(300, rng);
  QuantizerOptions options;
  options.coarse_probes = 1;
  auto quantizer = Quantizer::Create(vocabulary.view(), options);
  ASSERT_TRUE(quantizer.ok());
  for (size_t i = 0; i < 300; ++i) {
    const uint8_t* q = queries.data() + i * 128;
    uint32_t cell = 0;
    double cell_distance = 1e300;
    for (uint32_t c = 0; c < 9; ++c) {
      const double d = ExactSquaredDistance(q, vocabulary.coarse_centroids.data() + c * 128);
      if (d < cell_distance) cell_distance = d, cell = c;
    }
    const uint32_t word = quantizer->Assign(q);
    EXPECT_GE(word, vocabulary.coarse_word_offsets[cell]);
    EXPECT_LT(word, vocabulary.coarse_word_offsets[cell + 1]);
  }
}

TEST(QuantizerTest, RejectsInconsistentViews) {
  std::mt19937 rng(7);
  TrainedVocabulary vocabulary = RandomVocabulary(3, rng);
  VocabularyView view = vocabulary.view();
  view.num_words += 1;
  EXPECT_NE(Quantizer::Create(view).status().message().find("word_centroids"), std::string::npos);
  view = vocabulary.view();
  view.coarse_word_offsets = view.coarse_word_offsets.subspan(1);
  EXPECT_NE(Quantizer::Create(view).status().message().find("coarse_word_offsets"),
            std::string::npos);
  vocabulary.coarse_word_offsets[1] = 0;  // empty cell 0
  EXPECT_NE(Quantizer::Create(vocabulary.view()).status().message().find("no words"),
            std::string::npos);
  QuantizerOptions options;
  options.coarse_probes = 0;
  EXPECT_FALSE(options.Validate().ok());
  options = QuantizerOptions{};
  options.int8_search = Int8Search::kConfigured;
  EXPECT_NE(options.Validate().message().find("int8_search"), std::string::npos);
  vocabulary = RandomVocabulary(3, rng);
  auto quantizer = Quantizer::Create(vocabulary.view());
  ASSERT_TRUE(quantizer.ok());
  std::vector<uint8_t> descriptors(128 * 2);
  std::vector<uint32_t> words(1);
  EXPECT_FALSE(quantizer->AssignBatch(descriptors, 2, words).ok());
  std::vector<uint32_t> three(3);
  EXPECT_FALSE(quantizer->AssignBatch(descriptors, 3, three).ok());
}

// Every kernel the CPU has (float and integer, SIMD and portable).
std::vector<QuantizerKernel> AvailableKernels(const VocabularyView& vocabulary) {
  std::vector<QuantizerKernel> out;
  for (const QuantizerKernel kernel :
       {QuantizerKernel::kFloatPortable, QuantizerKernel::kFloatAvx2,
        QuantizerKernel::kInt8Portable, QuantizerKernel::kInt8Avx2,
        QuantizerKernel::kInt8Avx512Vnni}) {
    QuantizerOptions options;
    options.kernel = kernel;
    if (Quantizer::Create(vocabulary, options).ok()) out.push_back(kernel);
  }
  return out;
}

TEST(QuantizerTest, EveryKernelEqualsBruteForceWithAllProbes) {
  std::mt19937 rng(11);
  const TrainedVocabulary vocabulary = RandomVocabulary(17, rng);
  const std::vector<uint8_t> queries = RandomDescriptors(1500, rng);
  const size_t n = queries.size() / 128;
  std::vector<uint32_t> int8_reference;
  for (const QuantizerKernel kernel : AvailableKernels(vocabulary.view())) {
    QuantizerOptions options;
    options.coarse_probes = 17;
    options.kernel = kernel;
    auto quantizer = Quantizer::Create(vocabulary.view(), options);
    ASSERT_TRUE(quantizer.ok());
    EXPECT_EQ(quantizer->kernel(), kernel);
    std::vector<uint32_t> words(n);
    ASSERT_TRUE(quantizer->AssignBatch(queries, n, words).ok());
    for (size_t i = 0; i < n; ++i) {
      const uint8_t* q = queries.data() + i * 128;
      double best_distance = 0;
      BruteForceNearestWord(vocabulary.view(), q, &best_distance);
      const float* chosen = vocabulary.word_centroids.data() + words[i] * 128;
      ASSERT_LE(ExactSquaredDistance(q, chosen), best_distance + DistanceTolerance(q, chosen))
          << QuantizerKernelName(kernel) << " descriptor " << i;
    }
    // The integer kernels compute identical integer dots, hence identical words.
    const std::string name = QuantizerKernelName(kernel);
    if (name.rfind("int8", 0) == 0) {
      if (int8_reference.empty()) {
        int8_reference = words;
      } else {
        EXPECT_EQ(words, int8_reference) << name;
      }
    }
  }
}

TEST(QuantizerTest, Int8KernelsAgreeForEveryProbeCount) {
  std::mt19937 rng(12);
  const TrainedVocabulary vocabulary = RandomVocabulary(23, rng);
  const std::vector<uint8_t> queries = RandomDescriptors(600, rng);
  const size_t n = queries.size() / 128;
  for (uint32_t probes : {1u, 2u, 3u, 5u}) {
    std::vector<uint32_t> reference;
    for (const QuantizerKernel kernel :
         {QuantizerKernel::kInt8Portable, QuantizerKernel::kInt8Avx2,
          QuantizerKernel::kInt8Avx512Vnni}) {
      QuantizerOptions options;
      options.coarse_probes = probes;
      options.kernel = kernel;
      auto quantizer = Quantizer::Create(vocabulary.view(), options);
      if (!quantizer.ok()) continue;  // the CPU lacks it
      std::vector<uint32_t> words(n);
      QuantizerScratch scratch;
      ASSERT_TRUE(quantizer->AssignBatch(queries, n, words, &scratch).ok());
      if (reference.empty()) {
        reference = words;
      } else {
        EXPECT_EQ(words, reference) << QuantizerKernelName(kernel) << " probes " << probes;
      }
    }
  }
}

// The integer kernels this CPU has, portable first.
std::vector<QuantizerKernel> AvailableInt8Kernels(const VocabularyView& vocabulary) {
  std::vector<QuantizerKernel> out;
  for (const QuantizerKernel kernel : {QuantizerKernel::kInt8Portable, QuantizerKernel::kInt8Avx2,
                                       QuantizerKernel::kInt8Avx512Vnni}) {
    QuantizerOptions options;
    options.kernel = kernel;
    if (Quantizer::Create(vocabulary, options).ok()) out.push_back(kernel);
  }
  return out;
}

std::vector<uint32_t> AssignAll(const Quantizer& quantizer, const std::vector<uint8_t>& queries,
                                Int8Search search) {
  const size_t n = queries.size() / 128;
  std::vector<uint32_t> words(n);
  QuantizerScratch scratch;
  EXPECT_TRUE(quantizer.AssignBatch(queries, n, words, &scratch, 0, search).ok());
  return words;
}

// The 1/128-precision score F of int8_centroids.h, straight from its definition, in the
// re-ranking's arithmetic: |c|^2 - 2 x.round(c) - x.(round(128 c) - 128 round(c)) / 64.
double FineScore(const uint8_t* x, const float* c) {
  double norm = 0.0;
  int64_t coarse_dot = 0, low_dot = 0;
  for (int d = 0; d < 128; ++d) {
    norm += static_cast<double>(c[d]) * c[d];
    const double coarse = std::nearbyint(static_cast<double>(c[d]));
    const double fine = std::nearbyint(static_cast<double>(c[d]) * 128.0);
    coarse_dot += x[d] * static_cast<int64_t>(coarse);
    low_dot += x[d] * (static_cast<int64_t>(fine) - 128 * static_cast<int64_t>(coarse));
  }
  return norm - 2.0 * static_cast<double>(coarse_dot) - static_cast<double>(low_dot) / 64.0;
}

// The integer searches (one low_dot per candidate, the fused row selection, every panel without
// the bound, and the one-pass integral search) return the same words: every integer kernel, probe
// count and block size, on random vocabularies with uneven cells — with half-integer words
// (the integral search then applies to the coarse centroids only) and rounded to integers.
class Int8SearchesAgreeTest : public ::testing::TestWithParam<bool> {};

TEST_P(Int8SearchesAgreeTest, OnRandomVocabularies) {
  const bool integral = GetParam();
  std::mt19937 rng(21);
  const TrainedVocabulary vocabulary =
      integral ? Rounded(RandomVocabulary(23, rng)) : RandomVocabulary(23, rng);
  const std::vector<uint8_t> queries = RandomDescriptors(1500, rng);
  const size_t n = queries.size() / 128;
  for (const uint32_t probes : {1u, 2u, 3u, 5u, 9u, 23u}) {
    std::vector<uint32_t> reference;
    for (const QuantizerKernel kernel : AvailableInt8Kernels(vocabulary.view())) {
      for (const uint32_t block : {0u, 1u, 7u, 4096u}) {
        QuantizerOptions options;
        options.coarse_probes = probes;
        options.kernel = kernel;
        options.block_descriptors = block;
        auto quantizer = Quantizer::Create(vocabulary.view(), options);
        ASSERT_TRUE(quantizer.ok());
        EXPECT_EQ(quantizer->int8_search(), Int8Search::kIntegral);
        EXPECT_TRUE(quantizer->coarse_integral());
        EXPECT_EQ(quantizer->words_integral(), integral);
        const std::vector<uint32_t> panels = AssignAll(*quantizer, queries, Int8Search::kFusedRow);
        EXPECT_EQ(AssignAll(*quantizer, queries, Int8Search::kConfigured), panels);
        if (reference.empty()) reference = panels;
        for (const Int8Search search : {Int8Search::kCandidates, Int8Search::kFusedRow,
                                        Int8Search::kAllPanels, Int8Search::kIntegral}) {
          EXPECT_EQ(AssignAll(*quantizer, queries, search), reference)
              << QuantizerKernelName(kernel) << " " << Int8SearchName(search) << " probes "
              << probes << " block " << block;
        }
        for (size_t i = 0; i < n; i += 97) {
          EXPECT_EQ(quantizer->Assign(queries.data() + i * 128), panels[i]);
        }
      }
    }
    // With every cell probed, the word has the smallest F over the whole vocabulary.
    if (probes == 23) {
      for (size_t i = 0; i < n; ++i) {
        const uint8_t* q = queries.data() + i * 128;
        double best = 1e300;
        for (uint32_t w = 0; w < vocabulary.num_words; ++w) {
          best = std::min(best, FineScore(q, vocabulary.word_centroids.data() + w * 128));
        }
        ASSERT_EQ(FineScore(q, vocabulary.word_centroids.data() + reference[i] * 128), best)
            << "descriptor " << i;
      }
    }
  }
}

INSTANTIATE_TEST_SUITE_P(HalfIntegerAndIntegralWords, Int8SearchesAgreeTest, ::testing::Bool());

// Exact ties: copies of one word at other lanes and panels of its cell, and a second cell with the
// same coarse centroid holding another copy. Every search and integer kernel: the lowest index
// within the cell, and the better-ranked (lower) cell across cells; with half-integer words and
// with integral ones (the integral search's (score, slot) keys).
class Int8SearchesBreakTiesAlikeTest : public ::testing::TestWithParam<bool> {};

TEST_P(Int8SearchesBreakTiesAlikeTest, AtCopiesOfOneWord) {
  const bool integral = GetParam();
  std::mt19937 rng(22);
  TrainedVocabulary vocabulary = RandomVocabulary(6, rng);
  // Cells 0 and 1 get 40 words each (3 panels of 16).
  TrainedVocabulary tied;
  std::uniform_int_distribution<int> value(0, 255);
  tied.coarse_word_offsets.push_back(0);
  for (uint32_t c = 0; c < 6; ++c) {
    tied.coarse_centroids.insert(tied.coarse_centroids.end(),
                                 vocabulary.coarse_centroids.begin() + c * 128,
                                 vocabulary.coarse_centroids.begin() + (c + 1) * 128);
    const uint32_t size = c < 2 ? 40 : vocabulary.coarse_word_offsets[c + 1] -
                                           vocabulary.coarse_word_offsets[c];
    for (uint32_t i = 0; i < size * 128; ++i) {
      tied.word_centroids.push_back(value(rng) * 0.5f + 30.0f);
    }
    tied.coarse_word_offsets.push_back(tied.coarse_word_offsets.back() + size);
  }
  tied.num_words = tied.coarse_word_offsets.back();
  if (integral) tied = Rounded(tied);
  const uint32_t original = 5;
  for (const uint32_t copy : {21u, 37u, 40u + 2u, 40u + 30u}) {  // cell 0 panels 1, 2; cell 1
    std::copy_n(tied.word_centroids.begin() + original * 128, 128,
                tied.word_centroids.begin() + copy * 128);
  }
  // Cells 0 and 1 are the nearest cells of descriptors near the tied word (a tie: cell 0 first).
  for (const uint32_t cell : {0u, 1u}) {
    std::copy_n(tied.word_centroids.begin() + original * 128, 128,
                tied.coarse_centroids.begin() + cell * 128);
  }
  // Descriptors at the tied word (rounded, +-2 noise) and random ones.
  std::vector<uint8_t> queries = RandomDescriptors(200, rng);
  std::uniform_int_distribution<int> noise(-2, 2);
  for (int i = 0; i < 200; ++i) {
    for (int d = 0; d < 128; ++d) {
      const int v = static_cast<int>(std::lround(tied.word_centroids[original * 128 + d])) +
                    (i == 0 ? 0 : noise(rng));
      queries.push_back(static_cast<uint8_t>(std::clamp(v, 0, 255)));
    }
  }
  const size_t n = queries.size() / 128;
  for (const uint32_t probes : {1u, 2u, 6u}) {
    for (const QuantizerKernel kernel : AvailableInt8Kernels(tied.view())) {
      QuantizerOptions options;
      options.coarse_probes = probes;
      options.kernel = kernel;
      auto quantizer = Quantizer::Create(tied.view(), options);
      ASSERT_TRUE(quantizer.ok());
      EXPECT_EQ(quantizer->words_integral(), integral);
      const std::vector<uint32_t> exact = AssignAll(*quantizer, queries, Int8Search::kFusedRow);
      for (const Int8Search search :
           {Int8Search::kCandidates, Int8Search::kAllPanels, Int8Search::kIntegral}) {
        EXPECT_EQ(AssignAll(*quantizer, queries, search), exact)
            << QuantizerKernelName(kernel) << " " << Int8SearchName(search) << " probes " << probes;
      }
      size_t at_original = 0;
      for (size_t i = 200; i < n; ++i) {
        const uint8_t* q = queries.data() + i * 128;
        const double original_score = FineScore(q, tied.word_centroids.data() + original * 128);
        bool original_is_nearest = true;
        for (uint32_t w = 0; w < tied.num_words; ++w) {
          original_is_nearest &= FineScore(q, tied.word_centroids.data() + w * 128) >= original_score;
        }
        if (!original_is_nearest) continue;
        // Cell 0 ranks before cell 1 (same coarse score, lower index); within it the lowest
        // of the copies 5, 21, 37; cell 1's copies 42, 70 lose the tie across cells.
        ++at_original;
        EXPECT_EQ(exact[i], original) << "descriptor " << i << " probes " << probes;
      }
      EXPECT_GT(at_original, 150u) << "most descriptors near the tied word have it as nearest";
    }
  }
}

INSTANTIATE_TEST_SUITE_P(HalfIntegerAndIntegralWords, Int8SearchesBreakTiesAlikeTest,
                         ::testing::Bool());

// Integral centroids keep no low rows or low panels (all zero): the quantizer's copy of a
// 100-cell vocabulary is well under half of the float one's, and the searches that read low
// values still agree (Int8SearchesAgreeTest above runs them on integral words).
TEST(QuantizerTest, IntegralCentroidsHoldNoLowValues) {
  std::mt19937 rng(23);
  const TrainedVocabulary half = RandomVocabulary(100, rng);
  const TrainedVocabulary integral = Rounded(half);
  const index_internal::Int8Centroids float_words(half.word_centroids, half.coarse_word_offsets);
  const index_internal::Int8Centroids integral_words(integral.word_centroids,
                                                     integral.coarse_word_offsets);
  EXPECT_FALSE(float_words.integral());
  EXPECT_TRUE(integral_words.integral());
  std::printf("int8 copy of %u words: %zu B with low values, %zu B integral\n", half.num_words,
              float_words.heap_bytes(), integral_words.heap_bytes());
  EXPECT_LT(integral_words.heap_bytes(), float_words.heap_bytes() / 2);
  for (uint32_t g = 0; g < integral_words.num_groups(); ++g) {
    const int8_t* row = integral_words.low_row(integral_words.group_first(g));
    EXPECT_TRUE(std::all_of(row, row + integral_words.group_size(g) * 128,
                            [](int8_t v) { return v == 0; }));
  }
  // The per-word figures of Quantizer::Create's comment: 100 words per cell, as 10k words have.
  const TrainedVocabulary full_cells = RandomVocabulary(20, rng, /*cells_of=*/100);
  const index_internal::Int8Centroids full_float(full_cells.word_centroids,
                                                 full_cells.coarse_word_offsets);
  const TrainedVocabulary full_integral = Rounded(full_cells);
  const index_internal::Int8Centroids full_int(full_integral.word_centroids,
                                               full_integral.coarse_word_offsets);
  const double per_word_float = static_cast<double>(full_float.heap_bytes()) / full_cells.num_words;
  const double per_word_int = static_cast<double>(full_int.heap_bytes()) / full_cells.num_words;
  std::printf("per word at 100 words per cell: %.0f B with low values, %.0f B integral\n",
              per_word_float, per_word_int);
  EXPECT_NEAR(per_word_float, 440, 15);
  EXPECT_NEAR(per_word_int, 190, 10);
}

TEST(QuantizerTest, OutOfRangeCentroidsFallBackToFloat) {
  std::mt19937 rng(13);
  TrainedVocabulary vocabulary = RandomVocabulary(4, rng);
  vocabulary.word_centroids[5] = 300.0f;  // not a mean of uint8 values
  auto automatic = Quantizer::Create(vocabulary.view());
  ASSERT_TRUE(automatic.ok());
  const std::string name = QuantizerKernelName(automatic->kernel());
  EXPECT_EQ(name.rfind("float", 0), 0u) << name;
  QuantizerOptions options;
  options.kernel = QuantizerKernel::kInt8Portable;
  const auto rejected = Quantizer::Create(vocabulary.view(), options);
  ASSERT_FALSE(rejected.ok());
  EXPECT_NE(rejected.status().message().find("[0, 255]"), std::string::npos);
  vocabulary.word_centroids[5] = std::nanf("");
  EXPECT_FALSE(Quantizer::Create(vocabulary.view(), options).ok());
}

// A 2,000-word vocabulary of the castle map's descriptors (30k sampled, 8 k-means iterations).
StatusOr<TrainedVocabulary> TrainCastleVocabulary(const testing::CastleDescriptors& castle,
                                                  bool integer_centroids) {
  VocabularyTrainingOptions training;
  training.num_words = 2000;
  training.max_training_descriptors = 30000;
  training.iterations = 8;
  training.integer_centroids = integer_centroids;
  return TrainVocabulary(castle.map, castle.map.size() / 128, training);
}

// On real descriptors the integer search returns the float reference's word (they may differ
// only where two words are tied to rounding).
TEST(QuantizerTest, CastleInt8MatchesFloatReference) {
  CPFLOC_REQUIRE_DATASET(dataset, "strecha_castle_p30");
  Progress::SetQuiet(true);
  std::string error;
  testing::CastleDescriptors castle;
  ASSERT_TRUE(testing::ReadCastleDescriptors(dataset, &castle, &error)) << error;
  const std::vector<uint8_t>& queries = castle.queries;
  auto vocabulary = TrainCastleVocabulary(castle, /*integer_centroids=*/false);
  ASSERT_TRUE(vocabulary.ok()) << vocabulary.status().ToString();
  const size_t n = queries.size() / 128;
  for (uint32_t probes : {1u, 2u, 3u}) {
    QuantizerOptions reference_options;
    reference_options.coarse_probes = probes;
    reference_options.kernel = Quantizer::Create(vocabulary->view(), [] {
                                 QuantizerOptions o;
                                 o.kernel = QuantizerKernel::kFloatAvx2;
                                 return o;
                               }()).ok()
                                   ? QuantizerKernel::kFloatAvx2
                                   : QuantizerKernel::kFloatPortable;
    std::vector<uint32_t> reference(n), words(n);
    ASSERT_TRUE(
        Quantizer::Create(vocabulary->view(), reference_options)->AssignBatch(queries, n, reference).ok());
    QuantizerOptions options;
    options.coarse_probes = probes;
    auto quantizer = Quantizer::Create(vocabulary->view(), options);
    ASSERT_TRUE(quantizer.ok());
    ASSERT_TRUE(quantizer->AssignBatch(queries, n, words).ok());
    size_t same = 0;
    for (size_t i = 0; i < n; ++i) same += words[i] == reference[i];
    std::printf("castle, %u words, %zu queries, probes %u: %s equals %s for %zu (%.5f)\n",
                vocabulary->num_words, n, probes, QuantizerKernelName(quantizer->kernel()),
                QuantizerKernelName(reference_options.kernel), same,
                static_cast<double>(same) / n);
    EXPECT_GE(static_cast<double>(same), 0.999 * n);
    // The three integer searches agree on every descriptor, every kernel.
    for (const QuantizerKernel kernel : AvailableInt8Kernels(vocabulary->view())) {
      QuantizerOptions int8_options = options;
      int8_options.kernel = kernel;
      auto int8 = Quantizer::Create(vocabulary->view(), int8_options);
      ASSERT_TRUE(int8.ok());
      EXPECT_FALSE(int8->words_integral());
      for (const Int8Search search : {Int8Search::kCandidates, Int8Search::kFusedRow,
                                      Int8Search::kAllPanels, Int8Search::kIntegral}) {
        EXPECT_EQ(AssignAll(*int8, queries, search), words)
            << QuantizerKernelName(kernel) << " " << Int8SearchName(search) << " probes " << probes;
      }
    }
  }
}

// A vocabulary trained with integer centroids on real descriptors: the one-pass integral search
// is the default and returns the other searches' words for every query descriptor and kernel.
TEST(QuantizerTest, CastleIntegralSearchEqualsTheOtherSearches) {
  CPFLOC_REQUIRE_DATASET(dataset, "strecha_castle_p30");
  Progress::SetQuiet(true);
  std::string error;
  testing::CastleDescriptors castle;
  ASSERT_TRUE(testing::ReadCastleDescriptors(dataset, &castle, &error)) << error;
  auto vocabulary = TrainCastleVocabulary(castle, /*integer_centroids=*/true);
  ASSERT_TRUE(vocabulary.ok()) << vocabulary.status().ToString();
  for (const uint32_t probes : {1u, 2u, 3u}) {
    for (const QuantizerKernel kernel : AvailableInt8Kernels(vocabulary->view())) {
      QuantizerOptions options;
      options.coarse_probes = probes;
      options.kernel = kernel;
      auto quantizer = Quantizer::Create(vocabulary->view(), options);
      ASSERT_TRUE(quantizer.ok());
      ASSERT_TRUE(quantizer->coarse_integral() && quantizer->words_integral());
      const std::vector<uint32_t> integral =
          AssignAll(*quantizer, castle.queries, Int8Search::kConfigured);
      for (const Int8Search search :
           {Int8Search::kCandidates, Int8Search::kFusedRow, Int8Search::kAllPanels}) {
        EXPECT_EQ(AssignAll(*quantizer, castle.queries, search), integral)
            << QuantizerKernelName(kernel) << " " << Int8SearchName(search) << " probes " << probes;
      }
    }
  }
}

TEST(QuantizerTest, CastleRecallAgainstBruteForce) {
  CPFLOC_REQUIRE_DATASET(dataset, "strecha_castle_p30");
  Progress::SetQuiet(true);
  std::string error;
  testing::CastleDescriptors castle;
  ASSERT_TRUE(testing::ReadCastleDescriptors(dataset, &castle, &error)) << error;
  const std::vector<uint8_t>& map = castle.map;
  const std::vector<uint8_t>& queries_all = castle.queries;

  VocabularyTrainingOptions training;
  training.num_words = 1000;
  training.max_training_descriptors = 20000;
  training.iterations = 10;
  auto vocabulary = TrainVocabulary(map, map.size() / 128, training);
  ASSERT_TRUE(vocabulary.ok()) << vocabulary.status().ToString();
  EXPECT_EQ(vocabulary->num_words, 1000u);

  // Every 4th query descriptor (held-out images).
  std::vector<uint8_t> queries;
  for (size_t i = 0; i < queries_all.size() / 128; i += 4) {
    queries.insert(queries.end(), queries_all.begin() + i * 128, queries_all.begin() + (i + 1) * 128);
  }
  const size_t n = queries.size() / 128;
  std::vector<uint32_t> exact(n);
  std::vector<double> exact_distance(n);
  for (size_t i = 0; i < n; ++i) {
    exact[i] = BruteForceNearestWord(vocabulary->view(), queries.data() + i * 128, &exact_distance[i]);
  }
  double previous_recall = 0.0;
  const uint32_t num_coarse = vocabulary->num_coarse();
  for (uint32_t probes : {1u, 2u, 3u, 4u, num_coarse}) {
    QuantizerOptions options;
    options.coarse_probes = probes;
    auto quantizer = Quantizer::Create(vocabulary->view(), options);
    ASSERT_TRUE(quantizer.ok());
    std::vector<uint32_t> words(n);
    ASSERT_TRUE(quantizer->AssignBatch(queries, n, words).ok());
    size_t hits = 0;
    for (size_t i = 0; i < n; ++i) {
      const uint8_t* q = queries.data() + i * 128;
      const float* chosen = vocabulary->word_centroids.data() + words[i] * 128;
      hits += ExactSquaredDistance(q, chosen) <= exact_distance[i] + DistanceTolerance(q, chosen);
    }
    const double recall = static_cast<double>(hits) / n;
    std::printf("castle, %u words in %u cells, %zu queries: probes %u recall %.4f\n",
                vocabulary->num_words, num_coarse, n, probes, recall);
    EXPECT_GE(recall, previous_recall) << "more probes never lose the nearest word";
    previous_recall = recall;
    if (probes == 1) {
      EXPECT_GT(recall, 0.5);
    }
    if (probes == num_coarse) {
      EXPECT_EQ(hits, n);
    }
  }
}

}  // namespace
}  // namespace cpfloc
