// `cpfloc build` on the real castle map (strecha_castle_p30/map, COLMAP text + database).
#include <gtest/gtest.h>

#include <bit>
#include <filesystem>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>
#include <set>

#include "build/build_fixtures.h"
#include "build/model_builder.h"
#include "colmap/database.h"
#include "colmap/reconstruction_io.h"
#include "index/hamming_embedding.h"
#include "model/model.h"
#include "test_support/datasets.h"
#include "util/descriptor.h"
#include "util/progress.h"
#include "util/timer.h"

namespace cpfloc {
namespace {

using build_testing::ExpectContentMatchesInputs;
using build_testing::ExpectSameArrays;
using build_testing::ReadModelFile;

// The castle is built once (about a second) and shared by the tests of this suite.
class CastleBuildTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    Progress::SetQuiet(true);
    const std::string dataset = testing::DatasetPath("strecha_castle_p30");
    if (dataset.empty()) return;  // each test reports the missing dataset
    dir_ = new std::string(testing::MakeTempDir("cpfloc-castle-build"));
    options_ = new BuildOptions;
    options_->sparse_dir = dataset + "/map";
    options_->database_path = dataset + "/map/database.db";
    options_->out_path = *dir_ + "/castle.cpf";
    Timer timer;
    auto built = BuildModel(*options_);
    build_seconds_ = timer.ElapsedSeconds();
    if (!built.ok()) {
      build_error_ = new std::string(built.status().ToString());
      return;
    }
    report_ = new BuildReport(*built);
    std::cout << "castle build: " << build_seconds_ << " s (reading " << built->seconds_reading
              << ", vocabulary " << built->seconds_vocabulary << ", assignment "
              << built->seconds_assignment << ", embedding " << built->seconds_embedding
              << ", writing " << built->seconds_writing << ")\n";
    auto reconstruction = colmap::ReadReconstructionText(options_->sparse_dir);
    if (!reconstruction.ok()) {
      build_error_ = new std::string(reconstruction.status().ToString());
      return;
    }
    reconstruction_ = new colmap::Reconstruction(std::move(*reconstruction));
  }
  static void TearDownTestSuite() {
    if (dir_ != nullptr) std::filesystem::remove_all(*dir_);
    delete dir_;
    delete options_;
    delete report_;
    delete reconstruction_;
    delete build_error_;
    dir_ = nullptr;
    options_ = nullptr;
    report_ = nullptr;
    reconstruction_ = nullptr;
    build_error_ = nullptr;
  }

  // Call first in every test (after CPFLOC_REQUIRE_DATASET).
  void RequireBuilt() {
    ASSERT_EQ(build_error_, nullptr) << *build_error_;
    ASSERT_NE(report_, nullptr);
    ASSERT_NE(reconstruction_, nullptr);
  }

  static std::map<uint32_t, std::vector<uint8_t>> Descriptors() {
    auto db = colmap::FeatureDatabase::OpenReadOnly(options_->database_path);
    EXPECT_TRUE(db.ok()) << db.status().ToString();
    if (!db.ok()) return {};
    return build_testing::ReadAllDescriptors(**db, *reconstruction_);
  }

  static std::string* dir_;
  static BuildOptions* options_;
  static BuildReport* report_;
  static colmap::Reconstruction* reconstruction_;
  static std::string* build_error_;
  static double build_seconds_;
};

std::string* CastleBuildTest::dir_ = nullptr;
BuildOptions* CastleBuildTest::options_ = nullptr;
BuildReport* CastleBuildTest::report_ = nullptr;
colmap::Reconstruction* CastleBuildTest::reconstruction_ = nullptr;
std::string* CastleBuildTest::build_error_ = nullptr;
double CastleBuildTest::build_seconds_ = 0;

TEST_F(CastleBuildTest, CountsMatchTheDatasetReadme) {
  CPFLOC_REQUIRE_DATASET(dataset, "strecha_castle_p30");
  RequireBuilt();
  auto model = Model::Open(options_->out_path);
  ASSERT_TRUE(model.ok()) << model.status().ToString();
  const Model& m = **model;
  // README: 14,454 points, 24 map images, 56,382 observations (track elements).
  EXPECT_EQ(m.num_points(), 14454u);
  EXPECT_EQ(m.num_images(), 24u);
  uint64_t track_elements = 0;
  std::set<std::pair<uint64_t, uint32_t>> point_image_pairs;
  std::map<uint32_t, std::set<uint64_t>> points_of_image;
  for (const auto& [id, p] : reconstruction_->points3D) {
    track_elements += p.track.size();
    for (const auto& element : p.track) {
      point_image_pairs.insert({id, element.image_id});
      points_of_image[element.image_id].insert(id);
    }
  }
  EXPECT_EQ(track_elements, 56382u);
  // The visibility graph lists an image once per point, even where COLMAP has the point twice
  // in one image.
  EXPECT_EQ(m.num_observations(), point_image_pairs.size());
  EXPECT_EQ(report_->num_observations, point_image_pairs.size());
  for (uint32_t i = 0; i < m.num_images(); ++i) {
    const ModelImageInfo info = m.image_info(i);
    EXPECT_EQ(info.num_points_seen, points_of_image[info.colmap_image_id].size()) << info.name;
    EXPECT_EQ(m.visibility().image_num_points[i], info.num_points_seen);
  }
  EXPECT_GE(m.num_entries(), m.num_points());
  EXPECT_LE(m.num_entries(), track_elements);

  // Automatic vocabulary size: ChooseNumWords over the map's descriptors, recorded in metadata.
  const uint32_t chosen = ChooseNumWords(*options_, track_elements, m.num_points());
  EXPECT_EQ(chosen, 563u);  // 56,382 / 100
  EXPECT_EQ(m.num_words(), chosen);
  const auto metadata = nlohmann::json::parse(m.metadata_json());
  EXPECT_EQ(metadata["counts"]["words"], chosen);
  EXPECT_EQ(metadata["counts"]["points"], 14454);
  EXPECT_EQ(metadata["counts"]["observations"], point_image_pairs.size());
  EXPECT_NE(metadata["vocabulary"].get<std::string>().find("asked " + std::to_string(chosen)),
            std::string::npos)
      << metadata["vocabulary"];
  EXPECT_EQ(metadata["descriptors"], "rootsift");
  EXPECT_EQ(report_->descriptor_kind, "rootsift");
  EXPECT_EQ(m.signature_bits(), 64u);
  EXPECT_LT(build_seconds_, 20.0);
}

TEST_F(CastleBuildTest, EntriesSignaturesAndPointsMatchDirectComputation) {
  CPFLOC_REQUIRE_DATASET(dataset, "strecha_castle_p30");
  RequireBuilt();
  const ModelContent content = ReadModelFile(options_->out_path);
  const uint64_t checked =
      ExpectContentMatchesInputs(content, *reconstruction_, Descriptors(),
                                 static_cast<uint32_t>(options_->build_coarse_probes));
  EXPECT_EQ(checked, content.num_entries());
  // Entries grouped by word, points ascending within a word (one entry per (point, word)).
  for (uint32_t w = 0; w < content.num_words; ++w) {
    for (uint32_t e = content.word_entry_offsets[w] + 1; e < content.word_entry_offsets[w + 1];
         ++e) {
      ASSERT_LT(content.entry_point_ids[e - 1], content.entry_point_ids[e]) << "word " << w;
    }
  }
}

TEST_F(CastleBuildTest, TextAndBinaryReadersGiveIdenticalModels) {
  CPFLOC_REQUIRE_DATASET(dataset, "strecha_castle_p30");
  RequireBuilt();
  const std::string binary_dir = *dir_ + "/binary";
  ASSERT_TRUE(colmap::WriteReconstructionBinary(*reconstruction_, binary_dir).ok());
  ASSERT_TRUE(std::filesystem::exists(binary_dir + "/points3D.bin"));
  BuildOptions options = *options_;
  options.sparse_dir = binary_dir;
  options.out_path = *dir_ + "/castle-from-binary.cpf";
  auto built = BuildModel(options);
  ASSERT_TRUE(built.ok()) << built.status().ToString();
  const ModelContent from_text = ReadModelFile(options_->out_path);
  const ModelContent from_binary = ReadModelFile(options.out_path);
  ExpectSameArrays(from_text, from_binary);
  // Metadata equal except the source model folder.
  auto text_metadata = nlohmann::json::parse(from_text.metadata_json);
  auto binary_metadata = nlohmann::json::parse(from_binary.metadata_json);
  EXPECT_NE(text_metadata["source"]["sparse_dir"], binary_metadata["source"]["sparse_dir"]);
  text_metadata["source"].erase("sparse_dir");
  binary_metadata["source"].erase("sparse_dir");
  auto absolute = [](const std::string& p) {
    return std::filesystem::absolute(p).lexically_normal().string();
  };
  EXPECT_EQ(text_metadata["sources"][0]["sparse_dir"], absolute(options_->sparse_dir));
  EXPECT_EQ(binary_metadata["sources"][0]["sparse_dir"], absolute(binary_dir));
  text_metadata["sources"][0].erase("sparse_dir");
  binary_metadata["sources"][0].erase("sparse_dir");
  EXPECT_EQ(text_metadata, binary_metadata);
}

TEST_F(CastleBuildTest, PlainSiftDatabaseIsConvertedAndCloseToRootSift) {
  CPFLOC_REQUIRE_DATASET(dataset, "strecha_castle_p30");
  RequireBuilt();
  // The castle's RootSIFT turned back into COLMAP's L2 SIFT, as a --descriptor_normalization l2
  // extraction would have stored them.
  const auto root_sift = Descriptors();
  std::map<uint32_t, std::vector<uint8_t>> sift, reconverted;
  size_t max_difference = 0;
  for (const auto& [id, d] : root_sift) {
    sift[id] = build_testing::RootSiftToL2Sift(d);
    reconverted[id].resize(d.size());
    for (size_t k = 0; k < d.size(); k += kDescriptorDim) {
      SiftToRootSift(sift[id].data() + k, reconverted[id].data() + k);
    }
    for (size_t k = 0; k < d.size(); ++k) {
      max_difference =
          std::max<size_t>(max_difference, std::abs(int(d[k]) - int(reconverted[id][k])));
    }
  }
  std::cout << "RootSIFT -> L2 SIFT -> RootSIFT: max element difference " << max_difference << "\n";
  const std::string database = *dir_ + "/sift.db";
  build_testing::WriteDatabase(*reconstruction_, sift, database);

  // Same vocabulary as the RootSIFT model, so entries can be compared word by word.
  BuildOptions options = *options_;
  options.database_path = database;
  options.out_path = *dir_ + "/castle-sift.cpf";
  options.vocabulary_from = options_->out_path;
  auto built = BuildModel(options);
  ASSERT_TRUE(built.ok()) << built.status().ToString();
  EXPECT_NE(built->descriptor_kind.find("sift (converted"), std::string::npos)
      << built->descriptor_kind;
  const ModelContent from_sift = ReadModelFile(options.out_path);
  ExpectContentMatchesInputs(from_sift, *reconstruction_, reconverted,
                             static_cast<uint32_t>(options.build_coarse_probes));

  // Close to the RootSIFT model: nearly the same (point, word) entries, signatures a few bits
  // apart (rounding twice moves elements by a unit or two; medians move with them).
  const ModelContent from_root = ReadModelFile(options_->out_path);
  std::map<std::pair<uint32_t, uint32_t>, uint64_t> root_entries;
  for (uint32_t w = 0; w < from_root.num_words; ++w) {
    for (uint32_t e = from_root.word_entry_offsets[w]; e < from_root.word_entry_offsets[w + 1]; ++e)
      root_entries[{w, from_root.entry_point_ids[e]}] = from_root.entry_signatures[e];
  }
  uint64_t shared = 0, within_4_bits = 0, within_8_bits = 0, total_distance = 0;
  for (uint32_t w = 0; w < from_sift.num_words; ++w) {
    for (uint32_t e = from_sift.word_entry_offsets[w]; e < from_sift.word_entry_offsets[w + 1];
         ++e) {
      const auto it = root_entries.find({w, from_sift.entry_point_ids[e]});
      if (it == root_entries.end()) continue;
      ++shared;
      const int distance = std::popcount(it->second ^ from_sift.entry_signatures[e]);
      within_4_bits += distance <= 4;
      within_8_bits += distance <= 8;
      total_distance += distance;
    }
  }
  const double shared_fraction = double(shared) / double(from_root.num_entries());
  const double within_4 = double(within_4_bits) / double(shared);
  const double within_8 = double(within_8_bits) / double(shared);
  const double mean_distance = double(total_distance) / double(shared);
  std::cout << "SIFT vs RootSIFT model: " << shared << " of " << from_root.num_entries()
            << " entries shared (" << shared_fraction << "); signatures within 4 bits " << within_4
            << ", within 8 bits " << within_8 << ", mean distance " << mean_distance << " bits\n";
  // Unrelated 64-bit signatures are 32 bits apart on average; the same descriptor re-rounded
  // must stay a few bits from itself.
  EXPECT_GT(shared_fraction, 0.95);
  EXPECT_GT(within_4, 0.8);
  EXPECT_GT(within_8, 0.98);
  EXPECT_LT(mean_distance, 3.0);

  // --descriptors sift forces the same conversion.
  options.descriptor_input = DescriptorInput::kSift;
  options.out_path = *dir_ + "/castle-sift-forced.cpf";
  ASSERT_TRUE(BuildModel(options).ok());
  ExpectSameArrays(from_sift, ReadModelFile(options.out_path));
}

}  // namespace
}  // namespace cpfloc
