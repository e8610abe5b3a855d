#include "build/build_options.h"

#include <gtest/gtest.h>

namespace cpfloc {
namespace {

BuildOptions ValidOptions() {
  BuildOptions options;
  options.sparse_dir = "map";
  options.database_path = "map/database.db";
  options.out_path = "out.cpf";
  return options;
}

TEST(BuildOptionsTest, DefaultsWithPathsAreValid) {
  EXPECT_TRUE(ValidOptions().Validate().ok()) << ValidOptions().Validate().ToString();
}

TEST(BuildOptionsTest, MissingPathsNameTheFlag) {
  BuildOptions options = ValidOptions();
  options.sparse_dir.clear();
  EXPECT_NE(options.Validate().message().find("--sparse"), std::string::npos);
  options = ValidOptions();
  options.database_path.clear();
  EXPECT_NE(options.Validate().message().find("--database"), std::string::npos);
  options = ValidOptions();
  options.out_path.clear();
  EXPECT_NE(options.Validate().message().find("--out"), std::string::npos);
}

TEST(BuildOptionsTest, InvalidValuesNameFieldAndValue) {
  struct Case {
    void (*mutate)(BuildOptions&);
    const char* field;
    const char* value;
  };
  const Case cases[] = {
      {[](BuildOptions& o) { o.signature_bits = 32; }, "signature_bits", "32"},
      {[](BuildOptions& o) { o.signature_bits = 256; }, "signature_bits", "256"},
      {[](BuildOptions& o) { o.num_words = 1; }, "num_words", "1"},
      {[](BuildOptions& o) { o.min_words = 1; }, "min_words", "1"},
      {[](BuildOptions& o) {
         o.max_words = 100;
         o.min_words = 200;
       },
       "max_words", "100"},
      {[](BuildOptions& o) { o.descriptors_per_word = 0; }, "descriptors_per_word", ""},
      {[](BuildOptions& o) { o.build_coarse_probes = 0; }, "build_coarse_probes", "0"},
      {[](BuildOptions& o) { o.kmeans_iterations = 0; }, "kmeans_iterations", ""},
      {[](BuildOptions& o) { o.num_threads = 0; }, "num_threads", "0"},
      {[](BuildOptions& o) { o.num_threads = 1000; }, "num_threads", "1000"},
  };
  for (const Case& c : cases) {
    BuildOptions options = ValidOptions();
    c.mutate(options);
    const Status status = options.Validate();
    EXPECT_FALSE(status.ok()) << c.field;
    EXPECT_EQ(status.code(), StatusCode::kInvalidArgument) << c.field;
    EXPECT_NE(status.message().find(c.field), std::string::npos) << status.message();
    EXPECT_NE(status.message().find(c.value), std::string::npos) << status.message();
  }
}

TEST(BuildOptionsTest, SupportedSignatureBits) {
  for (uint32_t bits : {64u, 128u}) {
    BuildOptions options = ValidOptions();
    options.signature_bits = bits;
    EXPECT_TRUE(options.Validate().ok()) << bits;
  }
}

constexpr uint64_t kCastlePoints = 14454;

TEST(ChooseNumWordsTest, AboutOneWordPerDescriptorsPerWordWithinBounds) {
  const BuildOptions options = ValidOptions();
  // The castle map: 56,382 descriptors at 100 per word.
  EXPECT_EQ(ChooseNumWords(options, 56382, kCastlePoints), 56382u / options.descriptors_per_word);
  EXPECT_EQ(ChooseNumWords(options, 56382, kCastlePoints), 563u);
  // Small maps get the floor, big ones the paper's K.
  EXPECT_EQ(ChooseNumWords(options, 0, kCastlePoints), options.min_words);
  EXPECT_EQ(ChooseNumWords(options, 1000, kCastlePoints), options.min_words);
  EXPECT_EQ(ChooseNumWords(options, 8'000'000, kCastlePoints), options.max_words);
  EXPECT_EQ(options.max_words, 10000u);
  // Monotone in the number of descriptors.
  uint32_t previous = 0;
  for (uint64_t n = 0; n < 1'000'000; n += 7919) {
    const uint32_t k = ChooseNumWords(options, n, kCastlePoints);
    EXPECT_GE(k, previous);
    EXPECT_GE(k, options.min_words);
    EXPECT_LE(k, options.max_words);
    previous = k;
  }
}

TEST(ChooseNumWordsTest, ExplicitWordsAndDensityHonoured) {
  BuildOptions options = ValidOptions();
  options.num_words = 37;
  EXPECT_EQ(ChooseNumWords(options, 56382, kCastlePoints), 37u);
  options.num_words = 0;
  options.descriptors_per_word = 10;
  EXPECT_EQ(ChooseNumWords(options, 56382, kCastlePoints), 5638u);
  // An explicit K is not capped by the map's size either way.
  options.num_words = 40000;
  EXPECT_EQ(ChooseNumWords(options, 56382, kCastlePoints), 40000u);
}

TEST(ChooseNumWordsTest, TheCapGrowsAsTwoThirdsPowerOfThePointsBeyondDubrovnik) {
  BuildOptions options = ValidOptions();
  const uint64_t dubrovnik = options.max_words_points;
  EXPECT_EQ(dubrovnik, 1'890'000u);
  // Up to Dubrovnik's size: the paper's K, however many descriptors.
  EXPECT_EQ(MaxAutomaticWords(options, dubrovnik), 10000u);
  EXPECT_EQ(ChooseNumWords(options, 9'450'000, dubrovnik), 10000u);
  // 8x the points: 8^(2/3) = 4 times the words; 10 M points: 30,364 (5.291^(2/3) = 3.0364).
  EXPECT_EQ(MaxAutomaticWords(options, 8 * dubrovnik), 40000u);
  EXPECT_EQ(ChooseNumWords(options, 50'000'000, 10'000'000), 30364u);
  // The descriptors still bound it: a big map with few descriptors per point gets fewer words.
  EXPECT_EQ(ChooseNumWords(options, 2'000'000, 10'000'000), 20000u);  // 100 per word
  // At most kMaxNumWords.
  EXPECT_EQ(MaxAutomaticWords(options, 10'000 * dubrovnik), kMaxNumWords);
  // Monotone in the points.
  uint32_t previous = 0;
  for (uint64_t points = 1'000'000; points < 40'000'000; points += 777'777) {
    const uint32_t cap = MaxAutomaticWords(options, points);
    EXPECT_GE(cap, previous) << points;
    previous = cap;
  }
  // 0: the paper's fixed cap at any size.
  options.max_words_points = 0;
  EXPECT_EQ(ChooseNumWords(options, 50'000'000, 10'000'000), 10000u);
}

}  // namespace
}  // namespace cpfloc

namespace cpfloc {
namespace {

TEST(BuildOptionsTest, WordsCannotBeCombinedWithAReusedVocabulary) {
  BuildOptions options;
  options.sparse_dir = "sparse";
  options.database_path = "db";
  options.out_path = "out";
  options.vocabulary_from = "other.cpfm";
  options.num_words = 100;
  const Status status = options.Validate();
  EXPECT_EQ(status.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(status.message().find("--vocabulary-from"), std::string::npos) << status.message();
  options.num_words = 0;
  EXPECT_TRUE(options.Validate().ok());
}

TEST(BuildOptionsTest, IntegerCentroidsCannotBeCombinedWithAReusedVocabulary) {
  BuildOptions options;
  options.sparse_dir = "sparse";
  options.database_path = "db";
  options.out_path = "out";
  options.integer_centroids = true;
  EXPECT_TRUE(options.Validate().ok());
  options.vocabulary_from = "other.cpfm";
  const Status status = options.Validate();
  EXPECT_EQ(status.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(status.message().find("--integer-centroids"), std::string::npos) << status.message();
  EXPECT_NE(status.message().find("--vocabulary-from"), std::string::npos) << status.message();
}

}  // namespace
}  // namespace cpfloc
