#include "index/vocabulary_training.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <random>
#include <set>
#include <vector>

#include "index/kmeans.h"
#include "index/quantizer.h"
#include "model/model_content.h"
#include "util/progress.h"

namespace cpfloc {
namespace {

class VocabularyTrainingTest : public ::testing::Test {
 protected:
  void SetUp() override { Progress::SetQuiet(true); }
};

// `num_groups` super-clusters, each of `per_group` sub-clusters of `points` noisy copies of a
// centre. Super-clusters differ on a disjoint block of 32 dims (by 200), sub-clusters on 8 dims of
// that block (by 60); the noise is +-3 per dim, so every cluster is far from every other.
struct Clustered {
  std::vector<uint8_t> descriptors;
  std::vector<uint32_t> label;  // true cluster per descriptor
};

Clustered MakeClustered(int num_groups, int per_group, int points, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> noise(-3, 3);
  Clustered data;
  for (int g = 0; g < num_groups; ++g) {
    for (int s = 0; s < per_group; ++s) {
      uint8_t centre[128];
      for (int d = 0; d < 128; ++d) centre[d] = 20;
      for (int d = 0; d < 32; ++d) centre[(g * 32 + d) % 128] = 220;
      for (int d = 0; d < 8; ++d) centre[(g * 32 + s * 8 + d) % 128] = 160;
      for (int p = 0; p < points; ++p) {
        for (int d = 0; d < 128; ++d) {
          data.descriptors.push_back(static_cast<uint8_t>(centre[d] + noise(rng)));
        }
        data.label.push_back(static_cast<uint32_t>(g * per_group + s));
      }
    }
  }
  return data;
}

// Words of all descriptors with the exhaustive quantizer.
std::vector<uint32_t> AssignAll(const TrainedVocabulary& vocabulary,
                                const std::vector<uint8_t>& descriptors, uint32_t probes) {
  QuantizerOptions options;
  options.coarse_probes = probes;
  auto quantizer = Quantizer::Create(vocabulary.view(), options);
  EXPECT_TRUE(quantizer.ok()) << quantizer.status().ToString();
  std::vector<uint32_t> words(descriptors.size() / 128);
  EXPECT_TRUE(quantizer->AssignBatch(descriptors, words.size(), words).ok());
  return words;
}

TEST_F(VocabularyTrainingTest, KMeansRecoversClearClusters) {
  const Clustered data = MakeClustered(3, 3, 30, 7);  // 9 clusters of 30
  const std::vector<uint8_t>& descriptors = data.descriptors;
  const std::vector<uint32_t>& label = data.label;
  std::vector<uint32_t> members(label.size());
  for (uint32_t i = 0; i < members.size(); ++i) members[i] = i;
  for (uint64_t seed : {1ull, 2ull, 3ull}) {
    index_internal::KMeansSettings settings;
    settings.num_clusters = 9;
    settings.seed = seed;
    const auto result = index_internal::RunKMeans(descriptors.data(), members, settings);
    ASSERT_EQ(result.num_clusters(), 9u);
    // A bijection between true clusters and k-means clusters.
    std::map<uint32_t, std::set<uint32_t>> clusters_of_label, labels_of_cluster;
    for (size_t i = 0; i < label.size(); ++i) {
      clusters_of_label[label[i]].insert(result.assignment[i]);
      labels_of_cluster[result.assignment[i]].insert(label[i]);
    }
    for (const auto& [l, clusters] : clusters_of_label) EXPECT_EQ(clusters.size(), 1u) << l;
    for (const auto& [c, labels] : labels_of_cluster) EXPECT_EQ(labels.size(), 1u) << c;
  }
}

TEST_F(VocabularyTrainingTest, HierarchyRecoversNestedClusters) {
  const Clustered data = MakeClustered(4, 4, 30, 11);
  VocabularyTrainingOptions options;
  options.num_words = 16;
  options.num_coarse = 4;
  auto vocabulary = TrainVocabulary(data.descriptors, data.label.size(), options);
  ASSERT_TRUE(vocabulary.ok()) << vocabulary.status().ToString();
  EXPECT_EQ(vocabulary->num_words, 16u);
  EXPECT_EQ(vocabulary->num_coarse(), 4u);
  const std::vector<uint32_t> words = AssignAll(*vocabulary, data.descriptors, 4);
  std::map<uint32_t, std::set<uint32_t>> words_of_label, labels_of_word;
  for (size_t i = 0; i < words.size(); ++i) {
    words_of_label[data.label[i]].insert(words[i]);
    labels_of_word[words[i]].insert(data.label[i]);
  }
  EXPECT_EQ(words_of_label.size(), 16u);
  EXPECT_EQ(labels_of_word.size(), 16u);
  for (const auto& [l, w] : words_of_label) EXPECT_EQ(w.size(), 1u) << "cluster " << l;
}

TEST_F(VocabularyTrainingTest, IntegerCentroidsAreTheRoundedFloatCentroids) {
  const Clustered data = MakeClustered(4, 4, 30, 11);
  VocabularyTrainingOptions options;
  options.num_words = 16;
  options.num_coarse = 4;
  auto exact = TrainVocabulary(data.descriptors, data.label.size(), options);
  options.integer_centroids = true;
  auto rounded = TrainVocabulary(data.descriptors, data.label.size(), options);
  ASSERT_TRUE(exact.ok() && rounded.ok());
  EXPECT_EQ(rounded->coarse_word_offsets, exact->coarse_word_offsets);
  ASSERT_EQ(rounded->word_centroids.size(), exact->word_centroids.size());
  ASSERT_EQ(rounded->coarse_centroids.size(), exact->coarse_centroids.size());
  size_t fractional = 0;
  for (size_t i = 0; i < exact->word_centroids.size(); ++i) {
    const float r = rounded->word_centroids[i];
    EXPECT_EQ(r, std::nearbyint(exact->word_centroids[i])) << i;
    EXPECT_GE(r, 0.0f);
    EXPECT_LE(r, 255.0f);
    fractional += exact->word_centroids[i] != r;
  }
  for (size_t i = 0; i < exact->coarse_centroids.size(); ++i) {
    EXPECT_EQ(rounded->coarse_centroids[i], std::nearbyint(exact->coarse_centroids[i])) << i;
  }
  EXPECT_GT(fractional, 0u) << "the data should give some non-integer means to round";
  // The clusters are still told apart through the rounded vocabulary.
  const std::vector<uint32_t> words = AssignAll(*rounded, data.descriptors, 4);
  std::map<uint32_t, std::set<uint32_t>> labels_of_word;
  for (size_t i = 0; i < words.size(); ++i) labels_of_word[words[i]].insert(data.label[i]);
  EXPECT_EQ(labels_of_word.size(), 16u);
  for (const auto& [w, l] : labels_of_word) EXPECT_EQ(l.size(), 1u) << "word " << w;
}

TEST_F(VocabularyTrainingTest, DeterministicBySeedAndThreadCount) {
  const Clustered data = MakeClustered(4, 3, 40, 5);
  VocabularyTrainingOptions options;
  options.num_words = 30;
  options.num_coarse = 5;
  options.num_threads = 1;
  auto a = TrainVocabulary(data.descriptors, data.label.size(), options);
  options.num_threads = 2;
  auto b = TrainVocabulary(data.descriptors, data.label.size(), options);
  options.seed += 1;
  auto c = TrainVocabulary(data.descriptors, data.label.size(), options);
  ASSERT_TRUE(a.ok() && b.ok() && c.ok());
  EXPECT_EQ(a->coarse_centroids, b->coarse_centroids);
  EXPECT_EQ(a->coarse_word_offsets, b->coarse_word_offsets);
  EXPECT_EQ(a->word_centroids, b->word_centroids);
  EXPECT_NE(a->word_centroids, c->word_centroids) << "another seed should give another vocabulary";
}

TEST_F(VocabularyTrainingTest, SamplingIsDeterministic) {
  const Clustered data = MakeClustered(4, 2, 60, 9);
  VocabularyTrainingOptions options;
  options.num_words = 8;
  options.max_training_descriptors = 200;  // of 480
  auto a = TrainVocabulary(data.descriptors, data.label.size(), options);
  auto b = TrainVocabulary(data.descriptors, data.label.size(), options);
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ(a->word_centroids, b->word_centroids);
  EXPECT_EQ(a->num_words, 8u);
}

TEST_F(VocabularyTrainingTest, SmallCellsGetFewerWordsNeverEmptyOnes) {
  // Four far-apart groups; the coarse level (4 cells) finds them. Shares are 10 words per cell,
  // but group 2 holds 3 distinct descriptors (repeated) and group 3 only 5 descriptors.
  std::vector<uint8_t> descriptors;
  std::mt19937 rng(4);
  std::uniform_int_distribution<int> noise(0, 4);
  auto add = [&](int group, bool exact_copy_of = false, int copy_index = 0) {
    for (int d = 0; d < 128; ++d) {
      const int base = (d / 32 == group) ? 200 : 10;
      descriptors.push_back(
          static_cast<uint8_t>(exact_copy_of ? base + 7 * copy_index * (d % 2) : base + noise(rng)));
    }
  };
  for (int i = 0; i < 100; ++i) add(0);
  for (int i = 0; i < 100; ++i) add(1);
  for (int i = 0; i < 60; ++i) add(2, true, i % 3);
  for (int i = 0; i < 5; ++i) add(3);
  const size_t count = descriptors.size() / 128;

  VocabularyTrainingOptions options;
  options.num_words = 40;
  options.num_coarse = 4;
  auto vocabulary = TrainVocabulary(descriptors, count, options);
  ASSERT_TRUE(vocabulary.ok()) << vocabulary.status().ToString();
  ASSERT_EQ(vocabulary->num_coarse(), 4u);
  std::vector<uint32_t> words_per_cell;
  for (uint32_t c = 0; c < 4; ++c) {
    words_per_cell.push_back(vocabulary->coarse_word_offsets[c + 1] -
                             vocabulary->coarse_word_offsets[c]);
  }
  std::sort(words_per_cell.begin(), words_per_cell.end());
  EXPECT_EQ(words_per_cell, (std::vector<uint32_t>{3, 5, 10, 10}));
  EXPECT_EQ(vocabulary->num_words, 28u);
  EXPECT_EQ(vocabulary->word_centroids.size(), 28u * 128);

  // Every word holds training descriptors (one probe reproduces the training assignment).
  const std::vector<uint32_t> words = AssignAll(*vocabulary, descriptors, 1);
  std::vector<uint32_t> hits(vocabulary->num_words, 0);
  for (uint32_t w : words) ++hits[w];
  for (uint32_t w = 0; w < vocabulary->num_words; ++w) EXPECT_GT(hits[w], 0u) << "word " << w;
}

TEST_F(VocabularyTrainingTest, FewerDistinctDescriptorsThanWords) {
  std::vector<uint8_t> descriptors;
  for (int i = 0; i < 50; ++i) {
    for (int d = 0; d < 128; ++d) descriptors.push_back(static_cast<uint8_t>((i % 4) * 50 + d % 3));
  }
  VocabularyTrainingOptions options;
  options.num_words = 100;
  auto vocabulary = TrainVocabulary(descriptors, 50, options);
  ASSERT_TRUE(vocabulary.ok());
  EXPECT_EQ(vocabulary->num_words, 4u);  // four distinct descriptors
  EXPECT_LE(vocabulary->num_coarse(), 4u);
}

TEST_F(VocabularyTrainingTest, EvenWordShares) {
  EXPECT_EQ(EvenWordShares(10, 3), (std::vector<uint32_t>{4, 3, 3}));
  EXPECT_EQ(EvenWordShares(10000, 100), std::vector<uint32_t>(100, 100));
}

TEST_F(VocabularyTrainingTest, MoveIntoModelContent) {
  const Clustered data = MakeClustered(2, 2, 20, 3);
  VocabularyTrainingOptions options;
  options.num_words = 4;
  auto vocabulary = TrainVocabulary(data.descriptors, data.label.size(), options);
  ASSERT_TRUE(vocabulary.ok());
  const std::vector<float> words = vocabulary->word_centroids;
  ModelContent model;
  vocabulary->MoveInto(model);
  EXPECT_EQ(model.num_words, 4u);
  EXPECT_EQ(model.word_centroids, words);
  EXPECT_EQ(model.num_coarse(), 2u);
  EXPECT_EQ(model.coarse_centroids.size(), 2u * 128);
}

TEST_F(VocabularyTrainingTest, RejectsBadInput) {
  VocabularyTrainingOptions options;
  options.num_words = 0;
  EXPECT_NE(options.Validate().message().find("num_words"), std::string::npos);
  options = {};
  options.num_coarse = options.num_words + 1;
  EXPECT_NE(options.Validate().message().find("num_coarse"), std::string::npos);
  options = {};
  options.iterations = 0;
  EXPECT_NE(options.Validate().message().find("iterations"), std::string::npos);
  options = {};
  std::vector<uint8_t> descriptors(128 * 3, 1);
  EXPECT_FALSE(TrainVocabulary(descriptors, 0, options).ok());
  const auto too_short = TrainVocabulary(descriptors, 4, options);
  ASSERT_FALSE(too_short.ok());
  EXPECT_NE(too_short.status().message().find("384 bytes"), std::string::npos);
}

}  // namespace
}  // namespace cpfloc
