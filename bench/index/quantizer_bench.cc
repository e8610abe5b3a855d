// Vocabulary figures: training time (10k words from ~1M descriptors), Assign of 5,000 query
// descriptors for each quantizer kernel x 1-3 coarse probes at 10k words (100 x 100) and at the
// castle's ~1.1k words (34 cells), with the share of words equal to the float reference and the
// integer search's re-ranked candidates per descriptor; the integer searches (Int8Search, the same
// words) A/B per kernel; the recall of each probe count against the exhaustive search, and the
// Hamming-embedding signature batch.
//
// Data: the castle map's descriptors (144,540 RootSIFT) from $CPFLOC_DATASETS (default
// ../shared/datasets beside the checkout); the 1M training set
// is those descriptors resampled with +-6 uniform noise per dimension. Queries are the castle
// query images' descriptors (held out from the map).
#include <benchmark/benchmark.h>
#include <sqlite3.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <string>
#include <vector>

#include "index/hamming_embedding.h"
#include "index/quantizer.h"
#include "index/vocabulary_training.h"
#include "util/progress.h"
#include "util/timer.h"

namespace cpfloc {
namespace {

std::string DatasetRoot() {
  const char* env = std::getenv("CPFLOC_DATASETS");
  return env != nullptr ? env : CPFLOC_DEFAULT_DATASETS;
}

std::vector<uint8_t> ReadDescriptors(const std::string& path) {
  std::vector<uint8_t> out;
  sqlite3* db = nullptr;
  const std::string uri = "file:" + path + "?mode=ro";
  if (sqlite3_open_v2(uri.c_str(), &db, SQLITE_OPEN_READONLY | SQLITE_OPEN_URI, nullptr) != SQLITE_OK) {
    std::fprintf(stderr, "cannot open %s\n", path.c_str());
    std::exit(1);
  }
  sqlite3_stmt* statement = nullptr;
  sqlite3_prepare_v2(db, "SELECT rows, cols, data FROM descriptors ORDER BY image_id", -1,
                     &statement, nullptr);
  while (sqlite3_step(statement) == SQLITE_ROW) {
    const auto* data = static_cast<const uint8_t*>(sqlite3_column_blob(statement, 2));
    out.insert(out.end(), data, data + sqlite3_column_bytes(statement, 2));
  }
  sqlite3_finalize(statement);
  sqlite3_close(db);
  return out;
}

struct Fixture {
  std::vector<uint8_t> map;
  std::vector<uint8_t> queries;  // 5,000 castle query descriptors
  TrainedVocabulary vocabulary;  // 10k words trained on 1M resampled descriptors
  double training_seconds = 0;
  size_t training_count = 0;
  std::vector<float> projection64, thresholds64, projection128, thresholds128;
  TrainedVocabulary castle;  // 1,127 words in 34 cells trained on the castle map
  // The two with every centroid rounded (what VocabularyTrainingOptions::integer_centroids does
  // after training): the integral search's vocabularies.
  TrainedVocabulary vocabulary_rounded, castle_rounded;

  // Args value: 0 the 10k words, 1 castle, 2 / 3 the same rounded.
  const TrainedVocabulary& Vocabulary(int64_t which) const {
    switch (which) {
      case 1: return castle;
      case 2: return vocabulary_rounded;
      case 3: return castle_rounded;
      default: return vocabulary;
    }
  }
};

TrainedVocabulary Rounded(TrainedVocabulary v) {
  for (std::vector<float>* centroids : {&v.coarse_centroids, &v.word_centroids}) {
    for (float& c : *centroids) c = std::clamp(std::nearbyint(c), 0.0f, 255.0f);
  }
  return v;
}

const Fixture& GetFixture() {
  static const Fixture fixture = [] {
    Fixture f;
    const std::string root = DatasetRoot() + "/strecha_castle_p30";
    f.map = ReadDescriptors(root + "/map/database.db");
    const std::vector<uint8_t> queries = ReadDescriptors(root + "/queries/query_features.db");
    f.queries.assign(queries.begin(), queries.begin() + std::min<size_t>(queries.size(), 5000 * 128));

    const size_t map_count = f.map.size() / 128;
    f.training_count = 1'000'000;
    std::vector<uint8_t> training(f.training_count * 128);
    std::mt19937_64 rng(1);
    std::uniform_int_distribution<int> noise(-6, 6);
    for (size_t i = 0; i < f.training_count; ++i) {
      const uint8_t* base = f.map.data() + (rng() % map_count) * 128;
      for (int d = 0; d < 128; ++d) {
        training[i * 128 + d] = static_cast<uint8_t>(std::clamp(base[d] + noise(rng), 0, 255));
      }
    }
    VocabularyTrainingOptions options;  // defaults: 10k words, 100 x 100, 2 threads here
    const Timer timer;
    auto vocabulary = TrainVocabulary(training, f.training_count, options);
    f.training_seconds = timer.ElapsedSeconds();
    if (!vocabulary.ok()) {
      std::fprintf(stderr, "%s\n", vocabulary.status().ToString().c_str());
      std::exit(1);
    }
    f.vocabulary = std::move(vocabulary).value();
    VocabularyTrainingOptions castle_options;
    castle_options.num_words = 1127;
    f.castle = *TrainVocabulary(f.map, map_count, castle_options);
    f.vocabulary_rounded = Rounded(f.vocabulary);
    f.castle_rounded = Rounded(f.castle);

    // HE thresholds over the map descriptors' words (exhaustive assignment).
    QuantizerOptions exact;
    exact.coarse_probes = f.vocabulary.num_coarse();
    auto quantizer = Quantizer::Create(f.vocabulary.view(), exact);
    std::vector<uint32_t> words(map_count);
    (void)quantizer->AssignBatch(f.map, map_count, words);
    f.projection64 = *MakeRandomOrthogonalProjection(64, 1);
    f.thresholds64 = *ComputeMedianThresholds(f.projection64, 64, f.vocabulary.num_words, words,
                                              f.map, map_count);
    f.projection128 = *MakeRandomOrthogonalProjection(128, 1);
    f.thresholds128 = *ComputeMedianThresholds(f.projection128, 128, f.vocabulary.num_words,
                                               words, f.map, map_count);
    return f;
  }();
  return fixture;
}

void BM_TrainVocabulary10kFrom1M(benchmark::State& state) {
  const Fixture& f = GetFixture();
  for (auto _ : state) state.SetIterationTime(f.training_seconds);
  state.counters["words"] = f.vocabulary.num_words;
  state.counters["descriptors"] = static_cast<double>(f.training_count);
}
BENCHMARK(BM_TrainVocabulary10kFrom1M)->Iterations(1)->UseManualTime()->Unit(benchmark::kSecond);

void BM_TrainVocabulary10kCastleMap(benchmark::State& state) {
  const Fixture& f = GetFixture();
  for (auto _ : state) {
    auto vocabulary = TrainVocabulary(f.map, f.map.size() / 128, VocabularyTrainingOptions{});
    benchmark::DoNotOptimize(vocabulary);
    state.counters["words"] = vocabulary->num_words;
  }
}
BENCHMARK(BM_TrainVocabulary10kCastleMap)->Iterations(1)->Unit(benchmark::kSecond);

constexpr QuantizerKernel kKernels[] = {
    QuantizerKernel::kFloatAvx2, QuantizerKernel::kFloatPortable, QuantizerKernel::kInt8Avx512Vnni,
    QuantizerKernel::kInt8Avx2, QuantizerKernel::kInt8Portable};

// Items, the share of words equal to `reference` (counter `equal_name`), the integer search's
// candidates per descriptor and its rows with exactly k candidates (the bound decided them).
void SetAssignCounters(const std::vector<uint32_t>& words, const std::vector<uint32_t>& reference,
                       const char* equal_name, const QuantizerScratch& scratch,
                       const TrainedVocabulary& vocabulary, benchmark::State& state) {
  const size_t n = words.size();
  size_t same = 0;
  for (size_t i = 0; i < n; ++i) same += words[i] == reference[i];
  state.SetItemsProcessed(state.iterations() * n);
  state.counters["words"] = vocabulary.num_words;
  state.counters[equal_name] = static_cast<double>(same) / n;
  state.counters["candidates_per_desc"] =
      static_cast<double>(scratch.int8.reranked) / (static_cast<double>(state.iterations()) * n);
  if (scratch.int8.rows > 0) {
    state.counters["rows_k_candidates"] =
        static_cast<double>(scratch.int8.rows_k_candidates) / static_cast<double>(scratch.int8.rows);
  }
}

// Args: probes, kernel index into kKernels, vocabulary (0: 10k words, 1: castle 1.1k words).
void BM_Assign5000(benchmark::State& state) {
  const Fixture& f = GetFixture();
  const TrainedVocabulary& vocabulary = f.Vocabulary(state.range(2));
  QuantizerOptions options;
  options.coarse_probes = static_cast<uint32_t>(state.range(0));
  options.kernel = kKernels[state.range(1)];
  auto quantizer = Quantizer::Create(vocabulary.view(), options);
  if (!quantizer.ok()) {
    state.SkipWithError(quantizer.status().ToString().c_str());
    return;
  }
  const size_t n = f.queries.size() / 128;
  QuantizerOptions reference_options = options;
  reference_options.kernel = QuantizerKernel::kFloatAvx2;
  std::vector<uint32_t> words(n), reference(n);
  (void)Quantizer::Create(vocabulary.view(), reference_options)->AssignBatch(f.queries, n, reference);
  QuantizerScratch scratch;
  for (auto _ : state) {
    (void)quantizer->AssignBatch(f.queries, n, words, &scratch);
    benchmark::DoNotOptimize(words.data());
  }
  SetAssignCounters(words, reference, "equal_to_float", scratch, vocabulary, state);
  state.SetLabel(QuantizerKernelName(quantizer->kernel()));
}
BENCHMARK(BM_Assign5000)
    ->ArgsProduct({{1, 2, 3}, {0, 1, 2, 3, 4}, {0, 1}})
    ->ArgNames({"probes", "kernel", "castle"})
    ->MeasureProcessCPUTime()
    ->Unit(benchmark::kMillisecond);

// The integer searches (the same words) A/B: args probes, kernel index into kKernels (int8
// only), vocabulary (0: 10k words, 1: castle 1.1k words, 2 / 3: the same rounded to integers),
// search (0: kCandidates, the search before; 1: kFusedRow; 2: kAllPanels; 3: kIntegral, the
// default: kFusedRow on vocabularies 0 and 1), block (descriptors per block; 0: automatic).
void BM_Int8Search(benchmark::State& state) {
  const Fixture& f = GetFixture();
  const TrainedVocabulary& vocabulary = f.Vocabulary(state.range(2));
  QuantizerOptions options;
  options.coarse_probes = static_cast<uint32_t>(state.range(0));
  options.kernel = kKernels[state.range(1)];
  options.block_descriptors = static_cast<uint32_t>(state.range(4));
  auto quantizer = Quantizer::Create(vocabulary.view(), options);
  if (!quantizer.ok()) {
    state.SkipWithError(quantizer.status().ToString().c_str());
    return;
  }
  constexpr Int8Search kSearches[] = {Int8Search::kCandidates, Int8Search::kFusedRow,
                                      Int8Search::kAllPanels, Int8Search::kIntegral};
  const Int8Search search = kSearches[state.range(3)];
  const size_t n = f.queries.size() / 128;
  std::vector<uint32_t> words(n), reference(n);
  (void)quantizer->AssignBatch(f.queries, n, reference, nullptr, 0, Int8Search::kCandidates);
  QuantizerScratch scratch;
  for (auto _ : state) {
    (void)quantizer->AssignBatch(f.queries, n, words, &scratch, 0, search);
    benchmark::DoNotOptimize(words.data());
  }
  SetAssignCounters(words, reference, "equal_to_candidates", scratch, vocabulary, state);
  state.SetLabel(std::string(QuantizerKernelName(quantizer->kernel())) + " " +
                 Int8SearchName(search));
}
BENCHMARK(BM_Int8Search)
    ->ArgsProduct({{2}, {2, 3, 4}, {0, 1}, {0, 1, 2}, {0}})
    ->ArgsProduct({{2}, {2, 3, 4}, {2, 3}, {1, 3}, {0}})
    ->Args({2, 2, 0, 0, 8192})
    ->Args({2, 2, 0, 1, 8192})
    ->ArgNames({"probes", "kernel", "vocabulary", "search", "block"})
    ->MeasureProcessCPUTime()
    ->Unit(benchmark::kMillisecond);

void BM_AssignSingle(benchmark::State& state) {
  const Fixture& f = GetFixture();
  QuantizerOptions options;
  options.coarse_probes = 2;
  auto quantizer = Quantizer::Create(f.vocabulary.view(), options);
  size_t i = 0;
  const size_t n = f.queries.size() / 128;
  for (auto _ : state) {
    benchmark::DoNotOptimize(quantizer->Assign(f.queries.data() + (i++ % n) * 128));
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_AssignSingle)->Unit(benchmark::kMicrosecond);

void BM_Signatures5000(benchmark::State& state) {
  const Fixture& f = GetFixture();
  const uint32_t bits = static_cast<uint32_t>(state.range(0));
  HammingEmbeddingView view;
  view.signature_bits = bits;
  view.words_per_signature = bits / 64;
  view.projection = bits == 64 ? f.projection64 : f.projection128;
  view.thresholds = bits == 64 ? f.thresholds64 : f.thresholds128;
  // range(1): 0 portable, 1 float AVX2, 2 int16 AVX-512 VNNI first pass (+ float fallback).
  auto embedder = HammingEmbedder::Create(view, state.range(1) != 0, state.range(1) == 2);
  const size_t n = f.queries.size() / 128;
  std::vector<uint32_t> words(n);
  for (size_t i = 0; i < n; ++i) words[i] = static_cast<uint32_t>((i * 7919) % f.vocabulary.num_words);
  std::vector<uint64_t> signatures(n * bits / 64);
  for (auto _ : state) {
    (void)embedder->ComputeSignatures(words, f.queries, n, signatures);
    benchmark::DoNotOptimize(signatures.data());
  }
  state.SetItemsProcessed(state.iterations() * n);
  state.SetLabel(embedder->uses_int16() ? "int16-vnni" : embedder->uses_simd() ? "avx2" : "portable");
}
BENCHMARK(BM_Signatures5000)
    ->Args({64, 1})->Args({64, 2})->Args({128, 1})->Args({128, 2})->Args({64, 0})
    ->Unit(benchmark::kMillisecond);

// Recall of each probe count: the fraction of query descriptors whose word is the exhaustive
// search's word (the tests check the exhaustive search against double-precision brute force).
void PrintRecallTable(const TrainedVocabulary& vocabulary, const std::vector<uint8_t>& queries,
                      const char* label) {
  const size_t n = queries.size() / 128;
  QuantizerOptions exact;
  exact.coarse_probes = vocabulary.num_coarse();
  std::vector<uint32_t> reference(n), words(n);
  (void)Quantizer::Create(vocabulary.view(), exact)->AssignBatch(queries, n, reference);
  std::printf("recall vs exhaustive, %s (%u words, %u cells, %zu queries):", label,
              vocabulary.num_words, vocabulary.num_coarse(), n);
  for (uint32_t probes : {1u, 2u, 3u, 4u, 6u, 8u}) {
    QuantizerOptions options;
    options.coarse_probes = probes;
    (void)Quantizer::Create(vocabulary.view(), options)->AssignBatch(queries, n, words);
    size_t same = 0;
    for (size_t i = 0; i < n; ++i) same += words[i] == reference[i];
    std::printf("  p%u %.3f", probes, static_cast<double>(same) / n);
  }
  std::printf("\n");
}

void BM_RecallTable(benchmark::State& state) {
  const Fixture& f = GetFixture();
  for (auto _ : state) {
    PrintRecallTable(f.vocabulary, f.queries, "trained on 1M resampled castle");
    auto castle = TrainVocabulary(f.map, f.map.size() / 128, VocabularyTrainingOptions{});
    PrintRecallTable(*castle, f.queries, "trained on the castle map");
  }
}
BENCHMARK(BM_RecallTable)->Iterations(1)->Unit(benchmark::kSecond);

}  // namespace
}  // namespace cpfloc

int main(int argc, char** argv) {
  cpfloc::Progress::SetQuiet(true);
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
