#include "index/hamming_embedding.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <random>
#include <vector>

#include "index/deterministic_random.h"
#include "index/test_data.h"
#include "test_support/datasets.h"

namespace cpfloc {
namespace {

std::vector<uint8_t> RandomDescriptors(size_t n, std::mt19937& rng) {
  std::uniform_int_distribution<int> value(0, 255);
  std::vector<uint8_t> out(n * 128);
  for (uint8_t& b : out) b = static_cast<uint8_t>(value(rng));
  return out;
}

HammingEmbeddingView MakeView(uint32_t bits, const std::vector<float>& projection,
                              const std::vector<float>& thresholds) {
  HammingEmbeddingView view;
  view.signature_bits = bits;
  view.words_per_signature = bits / 64;
  view.projection = projection;
  view.thresholds = thresholds;
  return view;
}

TEST(HammingEmbeddingTest, ProjectionRowsAreOrthonormal) {
  for (uint32_t bits : {64u, 128u}) {
    auto projection = MakeRandomOrthogonalProjection(bits, 42);
    ASSERT_TRUE(projection.ok());
    ASSERT_EQ(projection->size(), bits * 128);
    for (uint32_t i = 0; i < bits; ++i) {
      for (uint32_t j = 0; j < bits; ++j) {
        double dot = 0;
        for (int d = 0; d < 128; ++d) dot += double((*projection)[i * 128 + d]) * (*projection)[j * 128 + d];
        // Float storage of unit vectors: each entry rounded by <= 2^-24 relative.
        EXPECT_NEAR(dot, i == j ? 1.0 : 0.0, 1e-6) << i << "," << j;
      }
    }
  }
}

TEST(HammingEmbeddingTest, ProjectionIsReproducibleBySeed) {
  auto a = MakeRandomOrthogonalProjection(64, 7);
  auto b = MakeRandomOrthogonalProjection(64, 7);
  auto c = MakeRandomOrthogonalProjection(64, 8);
  auto wide = MakeRandomOrthogonalProjection(128, 7);
  ASSERT_TRUE(a.ok() && b.ok() && c.ok() && wide.ok());
  EXPECT_EQ(std::memcmp(a->data(), b->data(), a->size() * sizeof(float)), 0);
  EXPECT_NE(*a, *c);
  EXPECT_EQ(std::memcmp(a->data(), wide->data(), a->size() * sizeof(float)), 0)
      << "B = 128 extends the B = 64 rows";
}

TEST(HammingEmbeddingTest, PortableRandomnessIsSound) {
  for (double x : {1e-300, 1e-5, 0.3, 0.5, 0.999999, 1.0, 2.0, 12345.678}) {
    EXPECT_NEAR(index_internal::PortableLog(x), std::log(x), 4e-16 * std::fabs(std::log(x)) + 1e-16)
        << x;
  }
  std::mt19937_64 rng(3);
  index_internal::PortableGaussian gaussian;
  double sum = 0, sum2 = 0;
  const int n = 200000;
  for (int i = 0; i < n; ++i) {
    const double g = gaussian(rng);
    sum += g;
    sum2 += g * g;
  }
  EXPECT_NEAR(sum / n, 0.0, 0.01);      // standard error 0.0022
  EXPECT_NEAR(sum2 / n, 1.0, 0.015);    // standard error 0.0032
}

TEST(HammingEmbeddingTest, RejectsUnsupportedBits) {
  EXPECT_FALSE(MakeRandomOrthogonalProjection(32, 1).ok());
  EXPECT_FALSE(MakeRandomOrthogonalProjection(96, 1).ok());
  EXPECT_NE(ValidateSignatureBits(256).message().find("256"), std::string::npos);
}

TEST(HammingEmbeddingTest, ThresholdsAreMediansOfAHandExample) {
  // P row i = unit vector e_(i % 128) so that (P x)_i = x_i for B = 64.
  std::vector<float> projection(64 * 128, 0.0f);
  for (int i = 0; i < 64; ++i) projection[i * 128 + i] = 1.0f;
  // Word 0: x_0 in {1, 5, 3} -> 3. Word 1: x_0 in {2, 10, 4, 8} -> (4 + 8) / 2 = 6.
  // Word 2: no items -> median over all 7 items = 4. Bit 1 is x_1 = 2 x_0.
  const std::vector<uint32_t> words = {0, 1, 0, 1, 1, 0, 1};
  const std::vector<int> x0 = {1, 2, 5, 10, 4, 3, 8};
  std::vector<uint8_t> descriptors(7 * 128, 0);
  for (int i = 0; i < 7; ++i) {
    descriptors[i * 128] = static_cast<uint8_t>(x0[i]);
    descriptors[i * 128 + 1] = static_cast<uint8_t>(2 * x0[i]);
  }
  auto thresholds = ComputeMedianThresholds(projection, 64, 3, words, descriptors, 7);
  ASSERT_TRUE(thresholds.ok()) << thresholds.status().ToString();
  ASSERT_EQ(thresholds->size(), 3u * 64);
  EXPECT_FLOAT_EQ((*thresholds)[0 * 64 + 0], 3.0f);
  EXPECT_FLOAT_EQ((*thresholds)[1 * 64 + 0], 6.0f);
  EXPECT_FLOAT_EQ((*thresholds)[2 * 64 + 0], 4.0f);
  EXPECT_FLOAT_EQ((*thresholds)[0 * 64 + 1], 6.0f);
  EXPECT_FLOAT_EQ((*thresholds)[1 * 64 + 1], 12.0f);
  EXPECT_FLOAT_EQ((*thresholds)[2 * 64 + 1], 8.0f);
  EXPECT_FLOAT_EQ((*thresholds)[0 * 64 + 5], 0.0f);  // all-zero component
}

TEST(HammingEmbeddingTest, ThresholdsRejectBadInput) {
  std::vector<float> projection(64 * 128, 0.0f);
  std::vector<uint8_t> descriptors(2 * 128, 0);
  const std::vector<uint32_t> words = {0, 5};
  auto bad_word = ComputeMedianThresholds(projection, 64, 3, words, descriptors, 2);
  ASSERT_FALSE(bad_word.ok());
  EXPECT_NE(bad_word.status().message().find("word_of_item[1] is 5"), std::string::npos);
  EXPECT_FALSE(ComputeMedianThresholds(projection, 128, 3, words, descriptors, 1).ok());
  EXPECT_FALSE(ComputeMedianThresholds(projection, 64, 6, words, descriptors, 3).ok());
}

TEST(HammingEmbeddingTest, BitsSplitTrainingItemsInHalves) {
  std::mt19937 rng(9);
  const uint32_t num_words = 20;
  const uint32_t per_word[2] = {101, 100};  // odd and even counts
  for (uint32_t bits : {64u, 128u}) {
    auto projection = MakeRandomOrthogonalProjection(bits, 11);
    ASSERT_TRUE(projection.ok());
    std::vector<uint32_t> words;
    for (uint32_t w = 0; w < num_words; ++w) {
      for (uint32_t i = 0; i < per_word[w % 2]; ++i) words.push_back(w);
    }
    const std::vector<uint8_t> descriptors = RandomDescriptors(words.size(), rng);
    auto thresholds =
        ComputeMedianThresholds(*projection, bits, num_words, words, descriptors, words.size());
    ASSERT_TRUE(thresholds.ok());
    const HammingEmbeddingView view = MakeView(bits, *projection, *thresholds);
    std::vector<std::vector<uint32_t>> set_count(num_words, std::vector<uint32_t>(bits, 0));
    for (size_t i = 0; i < words.size(); ++i) {
      uint64_t signature[2];
      ComputeSignature(view, words[i], descriptors.data() + i * 128, signature);
      for (uint32_t b = 0; b < bits; ++b) set_count[words[i]][b] += (signature[b / 64] >> (b % 64)) & 1;
    }
    // Distinct projections: exactly floor(n / 2) items lie strictly above the median.
    for (uint32_t w = 0; w < num_words; ++w) {
      for (uint32_t b = 0; b < bits; ++b) EXPECT_EQ(set_count[w][b], per_word[w % 2] / 2) << w << "/" << b;
    }
  }
}

TEST(HammingEmbeddingTest, SignatureMatchesDoublePrecisionAndBatch) {
  std::mt19937 rng(12);
  for (uint32_t bits : {64u, 128u}) {
    auto projection = MakeRandomOrthogonalProjection(bits, 5);
    ASSERT_TRUE(projection.ok());
    const uint32_t num_words = 10;
    std::vector<uint32_t> item_words(500);
    for (size_t i = 0; i < item_words.size(); ++i) item_words[i] = i % num_words;
    const std::vector<uint8_t> items = RandomDescriptors(item_words.size(), rng);
    auto thresholds = ComputeMedianThresholds(*projection, bits, num_words, item_words, items,
                                              item_words.size());
    ASSERT_TRUE(thresholds.ok());
    const HammingEmbeddingView view = MakeView(bits, *projection, *thresholds);

    const size_t n = 203;
    const std::vector<uint8_t> queries = RandomDescriptors(n, rng);
    std::vector<uint32_t> query_words(n);
    for (size_t i = 0; i < n; ++i) query_words[i] = (i * 7) % num_words;
    const uint32_t words_per_signature = bits / 64;
    std::vector<uint64_t> scalar(n * words_per_signature);
    for (size_t i = 0; i < n; ++i) {
      ComputeSignature(view, query_words[i], queries.data() + i * 128, &scalar[i * words_per_signature]);
    }
    size_t checked = 0;
    for (size_t i = 0; i < n; ++i) {
      for (uint32_t b = 0; b < bits; ++b) {
        double value = 0;
        for (int d = 0; d < 128; ++d) value += double((*projection)[b * 128 + d]) * queries[i * 128 + d];
        const double threshold = (*thresholds)[query_words[i] * bits + b];
        // Float accumulation of 128 terms with |P_i| = 1, |x| <= 2900: error < 128 * 2^-24 * 2900.
        if (std::fabs(value - threshold) < 0.03) continue;
        ++checked;
        const bool bit = (scalar[i * words_per_signature + b / 64] >> (b % 64)) & 1;
        EXPECT_EQ(bit, value > threshold) << "descriptor " << i << " bit " << b;
      }
    }
    EXPECT_GT(checked, n * bits * 99 / 100);

    for (const bool simd : {true, false}) {
      auto embedder = HammingEmbedder::Create(view, simd);
      ASSERT_TRUE(embedder.ok()) << embedder.status().ToString();
      std::vector<uint64_t> batch(n * words_per_signature);
      ASSERT_TRUE(embedder->ComputeSignatures(query_words, queries, n, batch).ok());
      if (!embedder->uses_simd()) {
        EXPECT_EQ(batch, scalar) << "the portable batch uses the reference arithmetic";
      } else {
        // FMA rounding may flip a bit whose projection is within float error of its threshold.
        uint32_t differing = 0;
        for (size_t i = 0; i < batch.size(); ++i) differing += std::popcount(batch[i] ^ scalar[i]);
        EXPECT_LE(differing, 2u);
      }
    }
  }
}

// The int16 (AVX-512 VNNI) first pass must give the float kernel's signatures bit for bit: on
// random descriptors, on the castle's real RootSIFT query descriptors, and on thresholds placed
// exactly on the descriptors' own projections (every bit undecided, all through the fallback).
void ExpectInt16MatchesFloat(uint32_t bits, const std::vector<uint8_t>& items, const std::vector<uint8_t>& queries,
                             uint32_t num_words, bool thresholds_on_queries) {
  auto projection = MakeRandomOrthogonalProjection(bits, 11);
  ASSERT_TRUE(projection.ok());
  const size_t num_items = items.size() / 128, n = queries.size() / 128;
  std::vector<uint32_t> item_words(num_items), query_words(n);
  for (size_t i = 0; i < num_items; ++i) item_words[i] = static_cast<uint32_t>(i % num_words);
  for (size_t i = 0; i < n; ++i) query_words[i] = static_cast<uint32_t>((i * 7) % num_words);
  std::vector<float> thresholds;
  if (thresholds_on_queries) {
    // One word per query, its thresholds the query's own projection (reference arithmetic).
    thresholds.resize(n * bits);
    for (size_t i = 0; i < n; ++i) {
      query_words[i] = static_cast<uint32_t>(i);
      ProjectDescriptor(*projection, bits, queries.data() + i * 128, thresholds.data() + i * bits);
    }
  } else {
    auto medians = ComputeMedianThresholds(*projection, bits, num_words, item_words, items, num_items);
    ASSERT_TRUE(medians.ok()) << medians.status().ToString();
    thresholds = std::move(medians).value();
  }
  const HammingEmbeddingView view = MakeView(bits, *projection, thresholds);
  auto float_path = HammingEmbedder::Create(view, /*allow_simd=*/true, /*allow_int16=*/false);
  auto int16_path = HammingEmbedder::Create(view, /*allow_simd=*/true, /*allow_int16=*/true);
  ASSERT_TRUE(float_path.ok() && int16_path.ok());
  if (!int16_path->uses_int16()) GTEST_SKIP() << "this CPU has no AVX-512 VNNI: the int16 pass is not used";
  std::vector<uint64_t> expected(n * bits / 64), actual(n * bits / 64);
  ASSERT_TRUE(float_path->ComputeSignatures(query_words, queries, n, expected).ok());
  ASSERT_TRUE(int16_path->ComputeSignatures(query_words, queries, n, actual).ok());
  size_t differing = 0;
  for (size_t i = 0; i < expected.size(); ++i) differing += expected[i] != actual[i];
  EXPECT_EQ(differing, 0u) << "of " << expected.size() << " signature words, B = " << bits;
}

TEST(HammingEmbeddingTest, Int16PassGivesTheFloatSignaturesOnRandomDescriptors) {
  std::mt19937 rng(3);
  for (uint32_t bits : {64u, 128u}) {
    ExpectInt16MatchesFloat(bits, RandomDescriptors(3000, rng), RandomDescriptors(2003, rng), 40, false);
    ExpectInt16MatchesFloat(bits, {}, RandomDescriptors(301, rng), 1, true);
  }
}

TEST(HammingEmbeddingTest, Int16PassGivesTheFloatSignaturesOnCastleDescriptors) {
  CPFLOC_REQUIRE_DATASET(dataset, "strecha_castle_p30");
  std::string error;
  testing::CastleDescriptors castle;
  ASSERT_TRUE(testing::ReadCastleDescriptors(dataset, &castle, &error)) << error;
  const std::vector<uint8_t>& map = castle.map;
  const std::vector<uint8_t>& queries = castle.queries;
  const std::vector<uint8_t> some_queries(queries.begin(), queries.begin() + std::min<size_t>(queries.size(), 128 * 1000));
  for (uint32_t bits : {64u, 128u}) {
    ExpectInt16MatchesFloat(bits, map, queries, 500, false);
    ExpectInt16MatchesFloat(bits, {}, some_queries, 1, true);
  }
}

TEST(HammingEmbeddingTest, EmbedderRejectsBadInput) {
  std::vector<float> projection(64 * 128, 0.0f), thresholds(3 * 64, 0.0f);
  HammingEmbeddingView view = MakeView(64, projection, thresholds);
  auto embedder = HammingEmbedder::Create(view);
  ASSERT_TRUE(embedder.ok());
  EXPECT_EQ(embedder->num_words(), 3u);
  std::vector<uint8_t> descriptors(128, 0);
  std::vector<uint64_t> out(1);
  const std::vector<uint32_t> bad = {3};
  EXPECT_NE(embedder->ComputeSignatures(bad, descriptors, 1, out).message().find("words[0] is 3"),
            std::string::npos);
  view.words_per_signature = 2;
  EXPECT_FALSE(HammingEmbedder::Create(view).ok());
  view = MakeView(128, projection, thresholds);
  EXPECT_FALSE(HammingEmbedder::Create(view).ok());
}

TEST(HammingEmbeddingTest, HammingDistanceHandExamples) {
  const uint64_t zero[2] = {0, 0};
  const uint64_t byte[2] = {0xFF, 0};
  const uint64_t ones[2] = {~0ull, ~0ull};
  const uint64_t mixed[2] = {0x8000000000000001ull, 0xF0F0ull};
  EXPECT_EQ(HammingDistance(zero, zero, 1), 0u);
  EXPECT_EQ(HammingDistance(zero, byte, 1), 8u);
  EXPECT_EQ(HammingDistance(zero, ones, 1), 64u);
  EXPECT_EQ(HammingDistance(byte, mixed, 1), 8u);  // 0xFF ^ (bit63|bit0): 7 + 1
  EXPECT_EQ(HammingDistance(zero, ones, 2), 128u);
  EXPECT_EQ(HammingDistance(zero, mixed, 2), 2u + 8u);
  EXPECT_EQ(HammingDistance(ones, mixed, 2), 62u + 56u);
}

}  // namespace
}  // namespace cpfloc
