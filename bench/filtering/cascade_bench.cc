// Timing of METHOD.md steps 2-8 on a random model of Dubrovnik's scale (1.89 M points, 10k words,
// ~550 entries per word, 6,044 images, ~5 images per point) and ~5k query descriptors.
//
// Signatures are drawn around 4 random modes per word with 30% bit noise, so two signatures of a
// word are ~27 bits apart on average and ~1-2% fall within tau = 19: about the tens of thousands
// of matches a real query gets. A "scene" of kSceneImages images sees points [0, kScenePoints);
// 20% of the query descriptors are near-copies (3 bits off) of entries of scene points, so voting
// finds the scene images and the later stages have work. Per-stage times come from
// CascadeDiagnostics (ms per query).
#include <benchmark/benchmark.h>

#include <cstdint>
#include <random>
#include <vector>

#include "filtering/filter_cascade.h"

namespace cpfloc {
namespace {

constexpr uint32_t kNumPoints = 1'890'000;
constexpr uint32_t kNumWords = 10'000;
constexpr uint32_t kEntriesPerWord = 550;
constexpr uint32_t kNumImages = 6'044;
constexpr uint32_t kImagesPerPoint = 5;
constexpr uint32_t kModesPerWord = 4;
constexpr uint32_t kNumQueryDescriptors = 5'000;
constexpr uint32_t kScenePoints = 20'000;
constexpr uint32_t kSceneImages = 40;
constexpr uint32_t kSceneDescriptorsPercent = 20;

uint64_t NoisyCopy(uint64_t mode, std::mt19937_64& rng) {
  // Each bit flips with probability 0.3 (= 0.5 * 0.6: AND of a random mask with a 60% mask).
  std::bernoulli_distribution flip(0.3);
  uint64_t noise = 0;
  for (int b = 0; b < 64; ++b) noise |= static_cast<uint64_t>(flip(rng)) << b;
  return mode ^ noise;
}

struct RandomModel {
  uint32_t words_per_signature;
  std::vector<uint64_t> modes;  // kNumWords * kModesPerWord * words_per_signature
  std::vector<uint32_t> word_offsets, point_ids;
  std::vector<uint64_t> signatures;
  std::vector<uint32_t> point_image_offsets;
  std::vector<uint16_t> point_image_ids;
  std::vector<uint32_t> image_num_points;
  InvertedFileView inverted_file;
  VisibilityView visibility;

  explicit RandomModel(uint32_t bits) : words_per_signature(bits / 64) {
    std::mt19937_64 rng(20190101);
    modes.resize(static_cast<size_t>(kNumWords) * kModesPerWord * words_per_signature);
    for (uint64_t& m : modes) m = rng();
    word_offsets.reserve(kNumWords + 1);
    word_offsets.push_back(0);
    point_ids.reserve(static_cast<size_t>(kNumWords) * kEntriesPerWord);
    signatures.reserve(point_ids.capacity() * words_per_signature);
    std::uniform_int_distribution<uint32_t> point(0, kNumPoints - 1);
    std::uniform_int_distribution<uint32_t> mode_of(0, kModesPerWord - 1);
    for (uint32_t w = 0; w < kNumWords; ++w) {
      for (uint32_t e = 0; e < kEntriesPerWord; ++e) {
        // Distinct points within a word: stride through a random start.
        point_ids.push_back((point(rng) / kEntriesPerWord) * kEntriesPerWord + e);
        const uint64_t* mode = Mode(w, mode_of(rng));
        for (uint32_t i = 0; i < words_per_signature; ++i)
          signatures.push_back(NoisyCopy(mode[i], rng));
      }
      word_offsets.push_back(static_cast<uint32_t>(point_ids.size()));
    }
    for (uint32_t& p : point_ids) p = std::min(p, kNumPoints - 1);
    point_image_offsets.reserve(kNumPoints + 1);
    point_image_offsets.push_back(0);
    image_num_points.assign(kNumImages, 0);
    std::uniform_int_distribution<uint32_t> base(0, kNumImages - 2 * kImagesPerPoint);
    std::uniform_int_distribution<uint32_t> scene_image(0, kSceneImages - 1);
    for (uint32_t p = 0; p < kNumPoints; ++p) {
      for (uint32_t i = 0; i < kImagesPerPoint; ++i) {
        // Scene points: distinct images among the first kSceneImages (i-th of 5 strided picks).
        const uint32_t image = p < kScenePoints
                                   ? (scene_image(rng) / kImagesPerPoint) * kImagesPerPoint + i
                                   : base(rng) / 2 * 2 + 2 * i;
        point_image_ids.push_back(static_cast<uint16_t>(image));
        image_num_points[image] += 1;
      }
      point_image_offsets.push_back(static_cast<uint32_t>(point_image_ids.size()));
    }
    inverted_file.num_words = kNumWords;
    inverted_file.words_per_signature = words_per_signature;
    inverted_file.word_entry_offsets = word_offsets;
    inverted_file.entry_point_ids = point_ids;
    inverted_file.entry_signatures = signatures;
    visibility.num_points = kNumPoints;
    visibility.num_images = kNumImages;
    visibility.point_image_offsets = point_image_offsets;
    visibility.point_image_ids16 = point_image_ids;
    visibility.image_num_points = image_num_points;
  }
  // Entries of scene points, as (word, entry) pairs.
  std::vector<std::pair<uint32_t, uint32_t>> SceneEntries() const {
    std::vector<std::pair<uint32_t, uint32_t>> out;
    for (uint32_t w = 0; w < kNumWords; ++w) {
      for (uint32_t e = word_offsets[w]; e < word_offsets[w + 1]; ++e) {
        if (point_ids[e] < kScenePoints) out.push_back({w, e});
      }
    }
    return out;
  }
  const uint64_t* Mode(uint32_t word, uint32_t mode) const {
    return modes.data() + (static_cast<size_t>(word) * kModesPerWord + mode) * words_per_signature;
  }
};

struct RandomQuery {
  std::vector<uint32_t> words;
  std::vector<uint64_t> signatures;
  std::vector<float> keypoints;
  RandomQuery(const RandomModel& model, uint64_t seed) {
    std::mt19937_64 rng(seed);
    std::uniform_int_distribution<uint32_t> word(0, kNumWords - 1), mode(0, kModesPerWord - 1);
    std::uniform_real_distribution<float> x(0, 1600), y(0, 1200);
    const auto scene = model.SceneEntries();
    std::uniform_int_distribution<size_t> scene_entry(0, scene.size() - 1);
    std::uniform_int_distribution<int> bit(0, 63);
    for (uint32_t i = 0; i < kNumQueryDescriptors; ++i) {
      if (i % 100 < kSceneDescriptorsPercent) {
        const auto [w, e] = scene[scene_entry(rng)];
        words.push_back(w);
        const size_t first = signatures.size();
        for (uint32_t k = 0; k < model.words_per_signature; ++k) {
          signatures.push_back(
              model.signatures[static_cast<size_t>(e) * model.words_per_signature + k]);
        }
        for (int flip = 0; flip < 3; ++flip) signatures[first] ^= 1ull << bit(rng);
      } else {
        const uint32_t w = word(rng);
        words.push_back(w);
        const uint64_t* m = model.Mode(w, mode(rng));
        for (uint32_t k = 0; k < model.words_per_signature; ++k)
          signatures.push_back(NoisyCopy(m[k], rng));
      }
      keypoints.push_back(x(rng));
      keypoints.push_back(y(rng));
    }
  }
  CascadeQuery View() const {
    CascadeQuery query;
    query.words = words;
    query.signatures = signatures;
    query.keypoints_xy = keypoints;
    query.image_width = 1600;
    query.image_height = 1200;
    return query;
  }
};

const RandomModel& Model(uint32_t bits) {
  static const RandomModel model64(64);
  if (bits == 64) return model64;
  static const RandomModel model128(128);
  return model128;
}

void BM_MatchAgainstInvertedFile(benchmark::State& state) {
  const uint32_t bits = static_cast<uint32_t>(state.range(0));
  const RandomModel& model = Model(bits);
  const RandomQuery query(model, 7);
  MatchingScratch scratch;
  std::vector<Match> matches;
  const uint32_t tau = bits == 64 ? 19 : 32;
  for (auto _ : state) {
    Status s = MatchAgainstInvertedFile(model.inverted_file, query.words, query.signatures, tau,
                                        scratch, matches);
    benchmark::DoNotOptimize(matches.data());
    if (!s.ok()) state.SkipWithError(s.ToString().c_str());
  }
  state.counters["matches"] = static_cast<double>(matches.size());
  state.counters["comparisons/s"] =
      benchmark::Counter(static_cast<double>(kNumQueryDescriptors) * kEntriesPerWord,
                         benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK(BM_MatchAgainstInvertedFile)->Arg(64)->Arg(128)->Unit(benchmark::kMillisecond);

void BM_FilterCascade(benchmark::State& state) {
  const uint32_t bits = static_cast<uint32_t>(state.range(0));
  const RandomModel& model = Model(bits);
  const RandomQuery query(model, 11 + state.thread_index());
  CascadeOptions options = bits == 64 ? CascadeOptions::Dubrovnik() : CascadeOptions::Sf0();
  CascadeScratch scratch;
  CascadeResult result;
  CascadeDiagnostics sum;
  for (auto _ : state) {
    Status s = RunFilterCascade(model.inverted_file, model.visibility, query.View(), options,
                                scratch, result);
    if (!s.ok()) state.SkipWithError(s.ToString().c_str());
    const CascadeDiagnostics& d = result.diagnostics;
    sum.matching_ms += d.matching_ms;
    sum.ratio_test_ms += d.ratio_test_ms;
    sum.scoring_ms += d.scoring_ms;
    sum.voting_ms += d.voting_ms;
    sum.visibility_ms += d.visibility_ms;
    sum.two_step_ms += d.two_step_ms;
    sum.qsr_ms += d.qsr_ms;
  }
  const auto avg = [&](double v) {
    return benchmark::Counter(v, benchmark::Counter::kAvgIterations);
  };
  state.counters["ms_match"] = avg(sum.matching_ms);
  state.counters["ms_ratio"] = avg(sum.ratio_test_ms);
  state.counters["ms_score"] = avg(sum.scoring_ms);
  state.counters["ms_vote"] = avg(sum.voting_ms);
  state.counters["ms_topk"] = avg(sum.visibility_ms);
  state.counters["ms_2step"] = avg(sum.two_step_ms);
  state.counters["ms_qsr"] = avg(sum.qsr_ms);
  const CascadeDiagnostics& d = result.diagnostics;
  state.counters["n_match"] = static_cast<double>(d.num_matches);
  state.counters["n_M"] = static_cast<double>(d.num_pool);
  state.counters["n_FC"] = static_cast<double>(d.num_feature_confident);
  state.counters["n_img"] = static_cast<double>(d.num_images_ranked);
  state.counters["n_VC"] = static_cast<double>(d.num_visibility_confident);
  state.counters["n_pool"] = static_cast<double>(d.num_visibility_pool);
  state.counters["n_sel"] = static_cast<double>(d.num_selected);
}
BENCHMARK(BM_FilterCascade)->Arg(64)->Arg(128)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_FilterCascade)->Arg(64)->Threads(2)->UseRealTime()->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace cpfloc

BENCHMARK_MAIN();
