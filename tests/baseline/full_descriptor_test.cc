// The full-descriptor baseline on the castle: the same (point, word) entries as the compact
// model, its memory exactly the bytes of its arrays, and both it and CPF localize every query;
// `cpfloc compare` prints a memory ratio equal to the ratio of the two measured sizes.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <nlohmann/json.hpp>

#include "baseline/full_descriptor_localizer.h"
#include "baseline/full_descriptor_model.h"
#include "build/model_builder.h"
#include "colmap/pose_file.h"
#include "colmap/query_list.h"
#include "eval/pose_error.h"
#include "features/query_source.h"
#include "model/model.h"
#include "model/model_writer.h"
#include "pipeline/localizer.h"
#include "test_support/datasets.h"

namespace cpfloc {
namespace {

struct CastleFixtureData {
  std::string dir;
  std::string castle;
  std::string model_path;
  ModelContent content;
  std::shared_ptr<const Model> model;
  std::shared_ptr<const FullDescriptorModel> baseline;
  ~CastleFixtureData() {
    model.reset();
    std::error_code ec;
    if (!dir.empty()) std::filesystem::remove_all(dir, ec);
  }
};

BuildOptions CastleBuildOptions(const std::string& castle, const std::string& out) {
  BuildOptions options;
  options.sparse_dir = castle + "/map";
  options.database_path = castle + "/map/database.db";
  options.out_path = out;
  return options;
}

// Built once per process.
const CastleFixtureData* Castle(const std::string& castle) {
  static std::unique_ptr<CastleFixtureData> data = [&]() -> std::unique_ptr<CastleFixtureData> {
    auto d = std::make_unique<CastleFixtureData>();
    d->dir = testing::MakeTempDir("cpfloc-baseline");
    d->castle = castle;
    d->model_path = d->dir + "/castle.cpfm";
    const BuildOptions options = CastleBuildOptions(castle, d->model_path);
    auto content = BuildModelContent(options, nullptr);
    if (!content.ok()) { ADD_FAILURE() << content.status().ToString(); return nullptr; }
    d->content = std::move(content).value();
    if (Status s = WriteModel(d->content, d->model_path); !s.ok()) { ADD_FAILURE() << s.ToString(); return nullptr; }
    auto model = Model::Open(d->model_path, ModelOpenOptions{false});
    if (!model.ok()) { ADD_FAILURE() << model.status().ToString(); return nullptr; }
    d->model = std::move(model).value();
    auto baseline = BuildFullDescriptorModel(options, d->content);
    if (!baseline.ok()) { ADD_FAILURE() << baseline.status().ToString(); return nullptr; }
    d->baseline = std::make_shared<const FullDescriptorModel>(std::move(baseline).value());
    return d;
  }();
  return data.get();
}

class FullDescriptorCastleTest : public ::testing::Test {
 protected:
  void SetUp() override {
    CPFLOC_REQUIRE_DATASET(castle, "strecha_castle_p30");
    data_ = Castle(castle);
    ASSERT_NE(data_, nullptr);
  }
  const CastleFixtureData* data_ = nullptr;
};

TEST_F(FullDescriptorCastleTest, SameEntriesAsTheCompactModel) {
  const FullDescriptorModel& b = *data_->baseline;
  EXPECT_EQ(b.num_words, data_->content.num_words);
  EXPECT_EQ(b.word_entry_offsets, data_->content.word_entry_offsets);
  EXPECT_EQ(b.entry_point_ids, data_->content.entry_point_ids);
  EXPECT_EQ(b.entry_descriptors.size(), 128 * b.num_entries());
  EXPECT_EQ(b.num_points(), data_->content.num_points());
}

TEST_F(FullDescriptorCastleTest, MemoryIsTheBytesOfItsArrays) {
  const FullDescriptorModel& b = *data_->baseline;
  const uint64_t entries = b.num_entries();
  const uint64_t expected = 4 * (b.coarse_centroids.size() + b.word_centroids.size()) +
                            4 * b.coarse_word_offsets.size() + 128 * entries + 4 * entries +
                            4 * (uint64_t{b.num_words} + 1) + 12 * uint64_t{b.num_points()} + 24;
  EXPECT_EQ(b.Memory().total_bytes(), expected);
  EXPECT_EQ(b.Memory().descriptor_bytes, 128 * entries);
  // Integer centroids count one byte per value, as the compact format stores them.
  FullDescriptorModel rounded;
  rounded.coarse_centroids = b.coarse_centroids;
  rounded.word_centroids = b.word_centroids;
  for (std::vector<float>* centroids : {&rounded.coarse_centroids, &rounded.word_centroids}) {
    for (float& v : *centroids) v = std::clamp(std::nearbyint(v), 0.0f, 255.0f);
  }
  FullDescriptorModel unrounded;
  unrounded.coarse_centroids = b.coarse_centroids;
  unrounded.word_centroids = b.word_centroids;
  EXPECT_EQ(unrounded.Memory().vocabulary_bytes - rounded.Memory().vocabulary_bytes,
            3 * (b.coarse_centroids.size() + b.word_centroids.size()));
}

TEST_F(FullDescriptorCastleTest, BaselineAndCpfLocalizeEveryCastleQuery) {
  const auto entries = colmap::ReadQueryList(data_->castle + "/queries/queries_with_intrinsics.txt");
  ASSERT_TRUE(entries.ok());
  const auto references = colmap::ReadPoseFile(data_->castle + "/queries/reference_poses.txt");
  ASSERT_TRUE(references.ok());
  const auto source = QuerySource::Open(data_->castle + "/queries/query_features.db");
  ASSERT_TRUE(source.ok());
  LocalizerOptions options;
  options.focal_mode = FocalMode::kKnown;
  FullDescriptorOptions baseline_options;
  baseline_options.localizer = options;
  const auto baseline = FullDescriptorLocalizer::Create(data_->baseline, baseline_options);
  ASSERT_TRUE(baseline.ok()) << baseline.status().ToString();
  const auto cpf = Localizer::Create(data_->model, options);
  ASSERT_TRUE(cpf.ok());
  ASSERT_EQ(entries->size(), 6u);
  for (const auto& entry : *entries) {
    const auto query = (*source)->Load(entry);
    ASSERT_TRUE(query.ok());
    const auto reference = std::find_if(references->begin(), references->end(),
                                        [&](const auto& p) { return p.name == entry.name; });
    ASSERT_NE(reference, references->end());
    for (const bool use_baseline : {true, false}) {
      const auto result = use_baseline ? (*baseline)->Localize(query->view()) : (*cpf)->Localize(query->view());
      ASSERT_TRUE(result.ok()) << result.status().ToString();
      const char* method = use_baseline ? "baseline" : "cpf";
      ASSERT_TRUE(result->success) << method << " " << entry.name << ": " << result->failure_reason;
      EXPECT_GE(result->num_inliers, 12u);
      const PoseError error = ComputePoseError(result->cam_from_world_rotation, result->cam_from_world_translation,
                                               reference->cam_from_world_rotation,
                                               reference->cam_from_world_translation);
      // The finest standard bin, (0.25 m, 2 deg).
      EXPECT_LT(error.position_m, 0.25) << method << " " << entry.name;
      EXPECT_LT(error.rotation_deg, 2.0) << method << " " << entry.name;
      if (use_baseline) {
        EXPECT_GT(result->cascade.num_ratio_test_passed, result->num_inliers / 2);
        EXPECT_LE(result->cascade.num_ratio_test_passed, result->cascade.num_matches);
      }
    }
  }
}

TEST_F(FullDescriptorCastleTest, RejectsAModelFromAnotherReconstruction) {
  ModelContent other = data_->content;
  other.point_colmap_ids[0] = 999999999;
  const auto built = BuildFullDescriptorModel(CastleBuildOptions(data_->castle, ""), other);
  ASSERT_FALSE(built.ok());
  EXPECT_NE(built.status().message().find("not in the compact model"), std::string::npos);
}

std::string RunCommand(const std::string& command, int* exit_code) {
  std::string output;
  FILE* pipe = popen(command.c_str(), "r");
  if (pipe == nullptr) return output;
  char buffer[4096];
  while (size_t n = fread(buffer, 1, sizeof(buffer), pipe)) output.append(buffer, n);
  const int status = pclose(pipe);
  *exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return output;
}

std::string CommonArguments(const CastleFixtureData& d) {
  return " --model " + d.model_path + " --queries " + d.castle + "/queries/queries_with_intrinsics.txt" +
         " --features " + d.castle + "/queries/query_features.db --reference " + d.castle +
         "/queries/reference_poses.txt --json";
}

TEST_F(FullDescriptorCastleTest, CompareMemoryRatioIsTheRatioOfMeasuredSizes) {
  int exit_code = -1;
  const std::string output =
      RunCommand(std::string(CPFLOC_BINARY) + " -q compare --sparse " + data_->castle + "/map --database " +
                     data_->castle + "/map/database.db" + CommonArguments(*data_),
                 &exit_code);
  ASSERT_EQ(exit_code, 0) << output;
  const nlohmann::json j = nlohmann::json::parse(output, nullptr, false);
  ASSERT_FALSE(j.is_discarded()) << output;
  const uint64_t compact = j["memory"]["compact_bytes"].get<uint64_t>();
  const uint64_t baseline = j["memory"]["baseline_bytes"].get<uint64_t>();
  EXPECT_EQ(compact, std::filesystem::file_size(data_->model_path));
  EXPECT_EQ(baseline, data_->baseline->Memory().total_bytes());
  EXPECT_DOUBLE_EQ(j["memory"]["ratio"].get<double>(), static_cast<double>(baseline) / compact);
  EXPECT_GT(j["memory"]["ratio"].get<double>(), 1.0);
  EXPECT_EQ(j["compact"]["num_localized"], 6);
  EXPECT_EQ(j["baseline"]["num_localized"], 6);
}

TEST_F(FullDescriptorCastleTest, AblationRunsTheFourVariants) {
  int exit_code = -1;
  const std::string output =
      RunCommand(std::string(CPFLOC_BINARY) + " -q ablation --focal unknown" + CommonArguments(*data_), &exit_code);
  ASSERT_EQ(exit_code, 0) << output;
  const nlohmann::json j = nlohmann::json::parse(output, nullptr, false);
  ASSERT_FALSE(j.is_discarded()) << output;
  ASSERT_EQ(j["variants"].size(), 4u);
  const char* labels[] = {"baseline voting", "without QSR", "without PFL", "full method"};
  for (size_t i = 0; i < 4; ++i) {
    EXPECT_EQ(j["variants"][i]["label"], labels[i]);
    EXPECT_EQ(j["variants"][i]["num_queries"], 6);
  }
  EXPECT_EQ(j["variants"][3]["num_localized"], 6);
}

// `cpfloc deviations`: our default, the paper preset and each deviation switched back alone, in
// both focal modes of one process (docs/BENCHMARKS.md, "Deviations from the paper, measured").
TEST_F(FullDescriptorCastleTest, DeviationsRunsEveryVariantInBothFocalModes) {
  int exit_code = -1;
  const std::string output =
      RunCommand(std::string(CPFLOC_BINARY) + " -q deviations --focal both" + CommonArguments(*data_), &exit_code);
  ASSERT_EQ(exit_code, 0) << output;
  const nlohmann::json j = nlohmann::json::parse(output, nullptr, false);
  ASSERT_FALSE(j.is_discarded()) << output;
  ASSERT_EQ(j["focal_modes"].size(), 2u);
  EXPECT_EQ(j["focal_modes"][0]["focal"], "known");
  EXPECT_EQ(j["focal_modes"][1]["focal"], "unknown");
  // PaperDeviationVariants() order (src/tools/compare_command.cc).
  const std::vector<std::string> labels = {
      "ours (default)", "paper preset", "paper ratio test (no +1)", "fixed alpha (paper's)",
      "step 10 on M^d(k1) (paper's)", "retry aux cap 1000", "retry P4Pf only (no focal grid)",
      "no early stopping",
      "most inliers, not MSAC", "no de-duplication", "no refinement", "query probes 4 (map's)",
      "lower median (authors)", "one PFL hyp. per sample", "image distance 24 (authors)",
      "paper, every P4Pf root a hyp.", "paper, P4Pf on distorted kp.", "P4Pf again, undistorted",
      "paper + our refinement"};
  for (const auto& mode : j["focal_modes"]) {
    ASSERT_EQ(mode["variants"].size(), labels.size());
    for (size_t i = 0; i < labels.size(); ++i) {
      EXPECT_EQ(mode["variants"][i]["label"], labels[i]);
      EXPECT_EQ(mode["variants"][i]["num_queries"], 6);
      EXPECT_EQ(mode["variants"][i]["num_localized"], 6) << labels[i];
    }
    // The refinement is what separates ours from the paper: without it the median position
    // error grows (castle, measured: 0.8 -> 14.7 cm known, 3.0 -> 13.7 cm unknown focal).
    const double ours = mode["variants"][0]["position_error_m"]["q50"].get<double>();
    const double unrefined = mode["variants"][10]["position_error_m"]["q50"].get<double>();
    EXPECT_GT(unrefined, 2.0 * ours) << mode["focal"];
  }
  // A bad --focal names the value.
  const std::string bad = RunCommand(std::string(CPFLOC_BINARY) + " -q deviations --focal sideways" +
                                         CommonArguments(*data_) + " 2>&1",
                                     &exit_code);
  EXPECT_NE(exit_code, 0);
  EXPECT_NE(bad.find("sideways"), std::string::npos) << bad;
}

}  // namespace
}  // namespace cpfloc
