// BuildModelContent / BuildModel on small synthetic maps written to temp dirs.
#include "build/model_builder.h"

#include <gtest/gtest.h>

#include <bit>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "build/build_fixtures.h"
#include "model/model.h"
#include "test_support/datasets.h"
#include "util/descriptor.h"
#include "util/progress.h"

namespace cpfloc {
namespace {

using build_testing::ExpectContentMatchesInputs;
using build_testing::ExpectSameArrays;
using build_testing::MakeScene;
using build_testing::ReadModelFile;
using build_testing::Scene;
using build_testing::SparseFormat;
using build_testing::WriteScene;
using build_testing::WrittenScene;

class ModelBuilderTest : public ::testing::Test {
 protected:
  void SetUp() override {
    Progress::SetQuiet(true);
    dir_ = testing::MakeTempDir("cpfloc-build-test");
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }

  BuildOptions OptionsFor(const WrittenScene& written, const std::string& out_name = "model.cpf") {
    BuildOptions options;
    options.sparse_dir = written.sparse_dir;
    options.database_path = written.database_path;
    options.out_path = dir_ + "/" + out_name;
    options.num_words = 32;  // small maps: keep several entries per word
    return options;
  }

  std::string dir_;
};

TEST_F(ModelBuilderTest, ContentMatchesIndependentRecomputation) {
  const Scene scene = MakeScene();
  const WrittenScene written = WriteScene(scene, dir_ + "/map");
  const BuildOptions options = OptionsFor(written);
  BuildReport report;
  auto content = BuildModelContent(options, &report);
  ASSERT_TRUE(content.ok()) << content.status().ToString();
  const uint64_t checked =
      ExpectContentMatchesInputs(*content, scene.reconstruction, scene.descriptors,
                                 static_cast<uint32_t>(options.build_coarse_probes));
  EXPECT_EQ(checked, content->num_entries());
  EXPECT_GE(content->num_entries(), content->num_points());
  EXPECT_EQ(content->num_words, 32u);

  uint64_t track_elements = 0;
  for (const auto& [id, p] : scene.reconstruction.points3D) track_elements += p.track.size();
  EXPECT_EQ(report.num_points, scene.reconstruction.points3D.size());
  EXPECT_EQ(report.num_images, scene.reconstruction.images.size());
  EXPECT_EQ(report.num_observations, content->num_observations());
  // Some points are seen twice by one image: the visibility graph counts the image once.
  EXPECT_LT(report.num_observations, track_elements);
  EXPECT_EQ(report.num_entries, content->num_entries());
  EXPECT_EQ(report.descriptor_kind, "rootsift");

  const auto metadata = nlohmann::json::parse(content->metadata_json);
  EXPECT_EQ(metadata["tool"], "cpfloc build");
  EXPECT_EQ(metadata["counts"]["points"], report.num_points);
  EXPECT_EQ(metadata["counts"]["observations"], report.num_observations);
  EXPECT_EQ(metadata["counts"]["entries"], report.num_entries);
  EXPECT_EQ(metadata["counts"]["words"], 32);
  EXPECT_EQ(metadata["options"]["num_words_requested"], 32);
  EXPECT_EQ(metadata["options"]["signature_bits"], 64);
  EXPECT_EQ(metadata["descriptors"], "rootsift");
  EXPECT_EQ(metadata["source"]["database"],
            std::filesystem::absolute(written.database_path).lexically_normal().string());
}

TEST_F(ModelBuilderTest, TextAndBinaryModelsGiveSameArrays) {
  const Scene scene = MakeScene();
  const WrittenScene text = WriteScene(scene, dir_ + "/text", SparseFormat::kText);
  const WrittenScene binary = WriteScene(scene, dir_ + "/binary", SparseFormat::kBinary);
  auto from_text = BuildModelContent(OptionsFor(text), nullptr);
  auto from_binary = BuildModelContent(OptionsFor(binary), nullptr);
  ASSERT_TRUE(from_text.ok()) << from_text.status().ToString();
  ASSERT_TRUE(from_binary.ok()) << from_binary.status().ToString();
  ExpectSameArrays(*from_text, *from_binary);
}

TEST_F(ModelBuilderTest, WrittenModelOpensWithTheBuiltContent) {
  const Scene scene = MakeScene();
  const WrittenScene written = WriteScene(scene, dir_ + "/map");
  const BuildOptions options = OptionsFor(written);
  auto content = BuildModelContent(options, nullptr);
  ASSERT_TRUE(content.ok()) << content.status().ToString();
  auto report = BuildModel(options);
  ASSERT_TRUE(report.ok()) << report.status().ToString();
  const ModelContent reopened = ReadModelFile(options.out_path);
  ExpectSameArrays(*content, reopened);  // the build is deterministic, the file lossless
  EXPECT_EQ(nlohmann::json::parse(reopened.metadata_json)["counts"],
            nlohmann::json::parse(content->metadata_json)["counts"]);
  EXPECT_EQ(build_testing::ListDirectory(dir_), (std::vector<std::string>{"map", "model.cpf"}));
}

TEST_F(ModelBuilderTest, DeterministicAcrossThreadCounts) {
  const Scene scene = MakeScene();
  const WrittenScene written = WriteScene(scene, dir_ + "/map");
  BuildOptions options = OptionsFor(written);
  options.num_threads = 1;
  auto one = BuildModelContent(options, nullptr);
  options.num_threads = 3;
  auto three = BuildModelContent(options, nullptr);
  ASSERT_TRUE(one.ok() && three.ok());
  ExpectSameArrays(*one, *three);
}

TEST_F(ModelBuilderTest, WordsOptionHonoured) {
  const Scene scene = MakeScene();
  const WrittenScene written = WriteScene(scene, dir_ + "/map");
  for (uint32_t words : {2u, 20u, 64u}) {
    BuildOptions options = OptionsFor(written);
    options.num_words = words;
    BuildReport report;
    auto content = BuildModelContent(options, &report);
    ASSERT_TRUE(content.ok()) << content.status().ToString();
    EXPECT_EQ(content->num_words, words);
    EXPECT_EQ(report.num_words, words);
    EXPECT_EQ(content->word_entry_offsets.size(), words + 1u);
    EXPECT_EQ(content->thresholds.size(), static_cast<size_t>(words) * 64);
    ExpectContentMatchesInputs(*content, scene.reconstruction, scene.descriptors,
                               static_cast<uint32_t>(options.build_coarse_probes));
  }
}

TEST_F(ModelBuilderTest, AutomaticWordsFollowChooseNumWords) {
  const Scene scene = MakeScene();
  const WrittenScene written = WriteScene(scene, dir_ + "/map");
  BuildOptions options = OptionsFor(written);
  options.num_words = 0;
  options.min_words = 2;
  options.descriptors_per_word = 25;
  uint64_t track_elements = 0;
  for (const auto& [id, p] : scene.reconstruction.points3D) track_elements += p.track.size();
  auto content = BuildModelContent(options, nullptr);
  ASSERT_TRUE(content.ok()) << content.status().ToString();
  EXPECT_EQ(content->num_words, ChooseNumWords(options, track_elements,
                                                 scene.reconstruction.points3D.size()));
  const auto metadata = nlohmann::json::parse(content->metadata_json);
  EXPECT_EQ(metadata["counts"]["words"], content->num_words);
  // The rule's inputs are recorded, so a model says how its K was chosen.
  EXPECT_EQ(metadata["options"]["max_words_points"], options.max_words_points);
}

TEST_F(ModelBuilderTest, AutomaticWordsGrowWithThePointsBeyondMaxWordsPoints) {
  // The growth at toy scale: a cap of 4 words up to an eighth of the scene's points, so the
  // scene gets about 4 * 8^(2/3) = 16 words, fewer than its descriptors allow. The builder must
  // hand the rule the map's points (not its descriptors, 5x as many).
  const Scene scene = MakeScene();
  const WrittenScene written = WriteScene(scene, dir_ + "/map");
  BuildOptions options = OptionsFor(written);
  const uint64_t points = scene.reconstruction.points3D.size();
  options.num_words = 0;
  options.min_words = 2;
  options.max_words = 4;
  options.descriptors_per_word = 1;
  options.max_words_points = points / 8;
  const double ratio = static_cast<double>(points) / static_cast<double>(points / 8);
  const auto expected = static_cast<uint32_t>(std::round(4.0 * std::pow(ratio, 2.0 / 3.0)));
  ASSERT_GE(expected, 16u);
  auto grown = BuildModelContent(options, nullptr);
  ASSERT_TRUE(grown.ok()) << grown.status().ToString();
  EXPECT_EQ(grown->num_words, expected);
  // The paper's fixed cap on the same scene.
  options.max_words_points = 0;
  auto fixed = BuildModelContent(options, nullptr);
  ASSERT_TRUE(fixed.ok()) << fixed.status().ToString();
  EXPECT_EQ(fixed->num_words, 4u);
}

TEST_F(ModelBuilderTest, Bits128) {
  const Scene scene = MakeScene();
  const WrittenScene written = WriteScene(scene, dir_ + "/map");
  BuildOptions options = OptionsFor(written);
  auto bits64 = BuildModelContent(options, nullptr);
  options.signature_bits = 128;
  ASSERT_TRUE(BuildModel(options).ok());
  const ModelContent bits128 = ReadModelFile(options.out_path);
  ASSERT_TRUE(bits64.ok());
  EXPECT_EQ(bits128.signature_bits, 128u);
  EXPECT_EQ(bits128.entry_signatures.size(), 2 * bits128.num_entries());
  EXPECT_EQ(bits128.thresholds.size(), static_cast<size_t>(bits128.num_words) * 128);
  ExpectContentMatchesInputs(bits128, scene.reconstruction, scene.descriptors,
                             static_cast<uint32_t>(options.build_coarse_probes));
  // Same seeds: same vocabulary and entries; the first 64 projection rows are the 64-bit ones.
  EXPECT_EQ(bits128.word_centroids, bits64->word_centroids);
  EXPECT_EQ(bits128.entry_point_ids, bits64->entry_point_ids);
  ASSERT_EQ(bits128.projection.size(), 128u * 128u);
  EXPECT_TRUE(
      std::equal(bits64->projection.begin(), bits64->projection.end(), bits128.projection.begin()));
}

TEST_F(ModelBuilderTest, VocabularyFromAnotherModel) {
  const Scene first = MakeScene();
  build_testing::SceneOptions second_options;
  second_options.seed = 99;
  second_options.num_points = 200;
  const Scene second = MakeScene(second_options);
  const WrittenScene first_written = WriteScene(first, dir_ + "/first");
  const WrittenScene second_written = WriteScene(second, dir_ + "/second");

  BuildOptions options = OptionsFor(first_written, "first.cpf");
  ASSERT_TRUE(BuildModel(options).ok());
  const ModelContent first_model = ReadModelFile(options.out_path);

  BuildOptions reuse = OptionsFor(second_written, "second.cpf");
  reuse.vocabulary_from = options.out_path;
  reuse.num_words = 0;
  reuse.projection_seed = 12345;  // ignored: the projection comes with the vocabulary
  BuildReport report;
  auto reused = BuildModelContent(reuse, &report);
  ASSERT_TRUE(reused.ok()) << reused.status().ToString();
  EXPECT_EQ(reused->num_words, first_model.num_words);
  EXPECT_EQ(reused->coarse_centroids, first_model.coarse_centroids);
  EXPECT_EQ(reused->coarse_word_offsets, first_model.coarse_word_offsets);
  EXPECT_EQ(reused->word_centroids, first_model.word_centroids);
  EXPECT_EQ(reused->projection, first_model.projection);
  EXPECT_EQ(reused->projection_seed, first_model.projection_seed);
  EXPECT_NE(report.vocabulary_source.find(
                std::filesystem::absolute(options.out_path).lexically_normal().string()),
            std::string::npos)
      << report.vocabulary_source;
  EXPECT_EQ(reused->num_points(), second.reconstruction.points3D.size());
  ExpectContentMatchesInputs(*reused, second.reconstruction, second.descriptors,
                             static_cast<uint32_t>(reuse.build_coarse_probes));

  // A 64-bit vocabulary serves a 128-bit model: same words, a fresh 128-row projection.
  reuse.signature_bits = 128;
  auto wider = BuildModelContent(reuse, nullptr);
  ASSERT_TRUE(wider.ok()) << wider.status().ToString();
  EXPECT_EQ(wider->word_centroids, first_model.word_centroids);
  EXPECT_EQ(wider->projection.size(), 128u * 128u);
  ExpectContentMatchesInputs(*wider, second.reconstruction, second.descriptors,
                             static_cast<uint32_t>(reuse.build_coarse_probes));
}

TEST_F(ModelBuilderTest, VocabularyFromTheOutputFileItself) {
  const Scene scene = MakeScene();
  const WrittenScene written = WriteScene(scene, dir_ + "/map");
  BuildOptions options = OptionsFor(written);
  ASSERT_TRUE(BuildModel(options).ok());
  const ModelContent before = ReadModelFile(options.out_path);
  options.vocabulary_from = options.out_path;  // rebuild in place, keeping the vocabulary
  options.num_words = 0;                       // the reused vocabulary fixes the word count
  auto rebuilt = BuildModel(options);
  ASSERT_TRUE(rebuilt.ok()) << rebuilt.status().ToString();
  ExpectSameArrays(before, ReadModelFile(options.out_path));
}

TEST_F(ModelBuilderTest, VocabularyFromMissingModelNamesTheFile) {
  const Scene scene = MakeScene();
  const WrittenScene written = WriteScene(scene, dir_ + "/map");
  BuildOptions options = OptionsFor(written);
  options.vocabulary_from = dir_ + "/no-such-model.cpf";
  options.num_words = 0;
  const auto result = BuildModel(options);
  ASSERT_FALSE(result.ok());
  EXPECT_NE(result.status().message().find("no-such-model.cpf"), std::string::npos)
      << result.status().ToString();
  EXPECT_FALSE(std::filesystem::exists(options.out_path));
}

TEST_F(ModelBuilderTest, BrokenVocabularyModelFailsBeforeTheMapIsRead) {
  // The database is missing too: had the map been read first, the error would name it. The
  // vocabulary model is checked first so that a bad --vocabulary-from fails at once, not after
  // minutes of reading descriptors.
  const WrittenScene written = WriteScene(MakeScene(), dir_ + "/map");
  BuildOptions options = OptionsFor(written);
  options.database_path = dir_ + "/no-such.db";
  options.num_words = 0;
  const std::string broken = dir_ + "/broken.cpf";
  {
    std::ofstream out(broken, std::ios::binary);
    out << std::string(200, 'x');
  }
  std::filesystem::create_directory(dir_ + "/a-directory.cpf");
  for (const std::string& vocabulary : {broken, dir_ + "/a-directory.cpf"}) {
    options.vocabulary_from = vocabulary;
    const auto result = BuildModelContent(options, nullptr);
    ASSERT_FALSE(result.ok()) << vocabulary;
    const std::string& message = result.status().message();
    EXPECT_NE(message.find("--vocabulary-from"), std::string::npos) << message;
    EXPECT_NE(message.find(vocabulary), std::string::npos) << message;
    EXPECT_EQ(message.find("no-such.db"), std::string::npos) << message;
  }
  options.vocabulary_from = broken;
  const auto result = BuildModelContent(options, nullptr);
  ASSERT_FALSE(result.ok());
  EXPECT_NE(result.status().message().find("not a cpfloc model file"), std::string::npos)
      << result.status().message();
}

TEST_F(ModelBuilderTest, PlainSiftIsDetectedAndConverted) {
  const Scene scene = MakeScene();
  std::map<uint32_t, std::vector<uint8_t>> sift, converted;
  for (const auto& [id, d] : scene.descriptors) {
    sift[id] = build_testing::RootSiftToL2Sift(d);
    converted[id].resize(d.size());
    for (size_t k = 0; k < d.size(); k += kDescriptorDim) {
      SiftToRootSift(sift[id].data() + k, converted[id].data() + k);
    }
  }
  const WrittenScene written = WriteScene(scene, dir_ + "/map", SparseFormat::kText, &sift);
  BuildOptions options = OptionsFor(written);
  BuildReport report;
  auto automatic = BuildModelContent(options, &report);
  ASSERT_TRUE(automatic.ok()) << automatic.status().ToString();
  EXPECT_NE(report.descriptor_kind.find("sift (converted"), std::string::npos)
      << report.descriptor_kind;
  EXPECT_EQ(nlohmann::json::parse(automatic->metadata_json)["descriptors"], report.descriptor_kind);
  ExpectContentMatchesInputs(*automatic, scene.reconstruction, converted,
                             static_cast<uint32_t>(options.build_coarse_probes));

  options.descriptor_input = DescriptorInput::kSift;
  auto forced = BuildModelContent(options, nullptr);
  ASSERT_TRUE(forced.ok());
  ExpectSameArrays(*automatic, *forced);

  // Declared RootSIFT: used as stored, no conversion.
  options.descriptor_input = DescriptorInput::kRootSift;
  auto unconverted = BuildModelContent(options, &report);
  ASSERT_TRUE(unconverted.ok());
  EXPECT_EQ(report.descriptor_kind, "rootsift");
  ExpectContentMatchesInputs(*unconverted, scene.reconstruction, sift,
                             static_cast<uint32_t>(options.build_coarse_probes));
}

TEST_F(ModelBuilderTest, RootSiftIsNotConvertedByDetection) {
  const Scene scene = MakeScene();
  const WrittenScene written = WriteScene(scene, dir_ + "/map");
  BuildOptions options = OptionsFor(written);
  BuildReport report;
  auto automatic = BuildModelContent(options, &report);
  ASSERT_TRUE(automatic.ok());
  EXPECT_EQ(report.descriptor_kind, "rootsift");
  options.descriptor_input = DescriptorInput::kSift;  // forcing conversion changes the model
  auto forced = BuildModelContent(options, &report);
  ASSERT_TRUE(forced.ok());
  EXPECT_NE(report.descriptor_kind, "rootsift");
  EXPECT_NE(automatic->entry_signatures, forced->entry_signatures);
}

TEST_F(ModelBuilderTest, ImageWithoutObservationsIsKeptWithZeroPoints) {
  Scene scene = MakeScene();
  colmap::Image lonely;
  lonely.image_id = 1000;
  lonely.name = "lonely.jpg";
  lonely.camera_id = 3;
  scene.reconstruction.images[lonely.image_id] = lonely;
  scene.descriptors[lonely.image_id];  // an empty descriptors row
  const WrittenScene written = WriteScene(scene, dir_ + "/map");
  auto content = BuildModelContent(OptionsFor(written), nullptr);
  ASSERT_TRUE(content.ok()) << content.status().ToString();
  ASSERT_EQ(content->images.size(), scene.reconstruction.images.size());
  EXPECT_EQ(content->images.back().name, "lonely.jpg");
  EXPECT_EQ(content->images.back().num_points_seen, 0u);
}

// Minimal case of the median rule: a word holding a single entry has that entry's projection
// as every threshold, and bit = projection > threshold is 0 for all bits.
TEST_F(ModelBuilderTest, SingleEntryWordHasAllZeroSignature) {
  build_testing::SceneOptions scene_options;
  scene_options.num_points = 1;
  scene_options.num_images = 2;
  scene_options.untriangulated_per_image = 0;
  const Scene scene = MakeScene(scene_options);
  const WrittenScene written = WriteScene(scene, dir_ + "/map");
  BuildOptions options = OptionsFor(written);
  options.num_words = 2;
  auto content = BuildModelContent(options, nullptr);
  ASSERT_TRUE(content.ok()) << content.status().ToString();
  ASSERT_GE(content->num_entries(), 1u);
  for (uint32_t w = 0; w < content->num_words; ++w) {
    if (content->word_entry_offsets[w + 1] - content->word_entry_offsets[w] != 1) continue;
    const uint32_t e = content->word_entry_offsets[w];
    EXPECT_EQ(content->entry_signatures[e], 0u) << std::hex << "word " << w << " entry " << e
                                                << " signature " << content->entry_signatures[e];
  }
}

// Library-level errors: the Status names the file and the record (the CLI tests check the
// exit code and that no file is left behind).
TEST_F(ModelBuilderTest, PointBeyondDescriptorsNamesImageAndIndex) {
  const Scene scene = MakeScene();
  auto descriptors = scene.descriptors;
  const uint32_t image_id = scene.reconstruction.images.begin()->first;
  descriptors[image_id].resize(3 * kDescriptorDim);  // 3 rows; the image's tracks use more
  const WrittenScene written = WriteScene(scene, dir_ + "/map", SparseFormat::kText, &descriptors);
  const auto result = BuildModelContent(OptionsFor(written), nullptr);
  ASSERT_FALSE(result.ok());
  const std::string& message = result.status().message();
  EXPECT_NE(message.find("image id " + std::to_string(image_id)), std::string::npos) << message;
  EXPECT_NE(message.find("beyond the 3 descriptors"), std::string::npos) << message;
  EXPECT_NE(message.find(written.database_path), std::string::npos) << message;
}

}  // namespace
}  // namespace cpfloc
