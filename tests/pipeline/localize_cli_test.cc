// `cpfloc build` + `cpfloc localize` (the binary, as a user runs it) give the same poses and
// diagnostics as the in-process Localizer.
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "colmap/pose_file.h"
#include "pipeline/castle_test_data.h"
#include "test_support/datasets.h"

namespace cpfloc::testing {
namespace {

struct CommandOutput {
  int exit_code = -1;
  std::string output;  // stdout + stderr
};

CommandOutput RunCpfloc(const std::string& arguments) {
  const std::string command = std::string(CPFLOC_BINARY) + " " + arguments + " 2>&1";
  CommandOutput result;
  FILE* pipe = popen(command.c_str(), "r");
  if (pipe == nullptr) return result;
  char buffer[4096];
  size_t n;
  while ((n = fread(buffer, 1, sizeof(buffer), pipe)) > 0) result.output.append(buffer, n);
  const int status = pclose(pipe);
  result.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return result;
}

std::string Quote(const std::string& s) { return "'" + s + "'"; }

// Temp dir of the CLI outputs, removed at exit.
struct CliDir {
  std::string path = MakeTempDir("cpfloc-cli-test");
  ~CliDir() {
    std::error_code ec;
    std::filesystem::remove_all(path, ec);
  }
};
const std::string& OutputDir() {
  static CliDir dir;
  return dir.path;
}

std::string ReadBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream bytes;
  bytes << in.rdbuf();
  return bytes.str();
}

class LocalizeCliTest : public CastleTest {
 protected:
  // Runs `cpfloc localize` and checks its poses and diagnostics against the in-process ones.
  // `extra_args` / `in_process`: further CLI arguments and the options they stand for (default:
  // none, the localizer's options); accuracy is checked for the default configuration only.
  void CompareWithInProcess(const std::string& focal, FocalMode mode, int threads,
                            const std::string& extra_args = "",
                            const LocalizerOptions* in_process = nullptr) {
    const std::string model = castle_->path;
    const std::string tag = focal + "_" + std::to_string(threads) + (extra_args.empty() ? "" : "_extra");
    const std::string out = OutputDir() + "/results_" + tag + ".txt";
    const std::string diagnostics = OutputDir() + "/diagnostics_" + tag + ".jsonl";
    const auto run = RunCpfloc("localize --model " + Quote(model) + " --queries " +
                         Quote(castle_dir_ + "/queries/queries_with_intrinsics.txt") +
                         " --features " + Quote(castle_dir_ + "/queries/query_features.db") +
                         " --out " + Quote(out) + " --focal " + focal + " --threads " +
                         std::to_string(threads) + " --diagnostics " + Quote(diagnostics) +
                         " " + extra_args);
    ASSERT_EQ(run.exit_code, 0) << run.output;
    EXPECT_NE(run.output.find("localized 6 / 6"), std::string::npos) << run.output;

    LocalizerOptions options = in_process != nullptr ? *in_process : localizer_->options();
    options.focal_mode = mode;
    const auto expected = LocalizeAll(*localizer_, queries_, options);

    const auto poses = colmap::ReadPoseFile(out);
    ASSERT_TRUE(poses.ok()) << poses.status().ToString();
    ASSERT_EQ(poses->size(), queries_.size());
    for (size_t i = 0; i < queries_.size(); ++i) {
      const auto& pose = (*poses)[i];
      EXPECT_EQ(pose.name, queries_[i].entry.name);
      ASSERT_TRUE(expected[i].success);
      // The file holds 17 significant digits: the same doubles up to the last bit or so.
      EXPECT_LT((pose.cam_from_world_rotation.coeffs() -
                 expected[i].cam_from_world_rotation.coeffs()).norm(), 1e-12)
          << pose.name;
      EXPECT_LT((pose.cam_from_world_translation - expected[i].cam_from_world_translation).norm(),
                1e-10)
          << pose.name;
      const PoseError error = ComputePoseError(pose.cam_from_world_rotation,
                                               pose.cam_from_world_translation,
                                               references_.at(pose.name));
      if (in_process == nullptr) {
        EXPECT_LE(error.position_m, 0.25) << pose.name;
        EXPECT_LE(error.rotation_deg, 2.0) << pose.name;
      }
    }

    std::ifstream lines(diagnostics);
    ASSERT_TRUE(lines.good()) << diagnostics;
    std::string line;
    size_t count = 0;
    while (std::getline(lines, line)) {
      ASSERT_LT(count, queries_.size());
      const auto j = nlohmann::json::parse(line, nullptr, /*allow_exceptions=*/false);
      ASSERT_FALSE(j.is_discarded()) << "line " << count + 1 << " is not JSON";
      EXPECT_EQ(j.at("name").get<std::string>(), queries_[count].entry.name);
      EXPECT_TRUE(j.at("success").get<bool>());
      const auto& r = expected[count];
      EXPECT_EQ(j.at("num_inliers").get<size_t>(), r.num_inliers);
      EXPECT_EQ(j.at("counts").at("matches").get<size_t>(), r.cascade.num_matches);
      EXPECT_EQ(j.at("counts").at("qsr_selected").get<size_t>(), r.cascade.num_selected);
      EXPECT_EQ(j.at("counts").at("geometry_filtered").get<size_t>(), r.pose.num_geometry_filtered);
      EXPECT_EQ(j.at("inlier_point_ids").get<std::vector<uint32_t>>(), r.inlier_point_ids);
      EXPECT_EQ(j.at("pose").at("focal_known").get<bool>(), mode == FocalMode::kKnown);
      EXPECT_NEAR(j.at("focal_length").get<double>(), r.focal_length, 1e-9 * r.focal_length);
      ++count;
    }
    EXPECT_EQ(count, queries_.size());
  }
};

// `cpfloc build` writes byte for byte the model the in-process builder writes (the one the
// other tests localize against): the build is deterministic and the CLI adds nothing.
TEST_F(LocalizeCliTest, BuildWritesTheSameModelAsTheInProcessBuilder) {
  const std::string out = OutputDir() + "/castle_cli.cpfm";
  const auto run = RunCpfloc("build --sparse " + Quote(castle_dir_ + "/map") + " --database " +
                             Quote(castle_dir_ + "/map/database.db") + " --out " + Quote(out));
  ASSERT_EQ(run.exit_code, 0) << run.output;
  const std::string cli_bytes = ReadBytes(out);
  const std::string in_process_bytes = ReadBytes(castle_->path);
  ASSERT_FALSE(cli_bytes.empty());
  EXPECT_EQ(cli_bytes.size(), in_process_bytes.size());
  EXPECT_TRUE(cli_bytes == in_process_bytes) << "the CLI model differs from " << castle_->path;
}

TEST_F(LocalizeCliTest, KnownFocalPosesEqualInProcessOnes) {
  CompareWithInProcess("known", FocalMode::kKnown, 1);
}

TEST_F(LocalizeCliTest, UnknownFocalPosesEqualInProcessOnesWithTwoThreads) {
  CompareWithInProcess("unknown", FocalMode::kUnknown, 2);
}

// --preset paper is LocalizerOptions::PaperPreset(); the deviation switches are reachable by
// name: with every one of them at our value, --param turns the paper preset back into the
// default configuration.
TEST_F(LocalizeCliTest, PaperPresetAndItsSwitchesByName) {
  LocalizerOptions paper = LocalizerOptions::PaperPreset();
  paper.focal_mode = FocalMode::kUnknown;
  CompareWithInProcess("unknown", FocalMode::kUnknown, 1, "--preset paper", &paper);
  const LocalizerOptions defaults = localizer_->options();
  CompareWithInProcess("known", FocalMode::kKnown, 1,
                       "--preset paper --param ratio_test_offset=1 --param ransac_confidence=0.9999"
                       " --param msac_scoring=1 --param deduplicate_hypotheses=1"
                       " --param pfl_lower_median=0 --param refine_final_pose=1"
                       " --param coarse_probes=2 --param pfl_one_hypothesis_per_sample=0"
                       " --param pfl_undistort_selection=0 --param geometry_filter_whole_pool=1",
                       &defaults);
}

TEST_F(LocalizeCliTest, BadArgumentsFailWithAMessageNamingThem) {
  const std::string queries = Quote(castle_dir_ + "/queries/queries_with_intrinsics.txt");
  const std::string features = Quote(castle_dir_ + "/queries/query_features.db");
  const std::string out = Quote(OutputDir() + "/bad.txt");
  const std::string model = Quote(castle_->path);

  const auto bad_focal = RunCpfloc("localize --model " + model + " --queries " + queries +
                             " --features " + features + " --out " + out + " --focal sometimes");
  EXPECT_NE(bad_focal.exit_code, 0);
  EXPECT_NE(bad_focal.output.find("sometimes"), std::string::npos) << bad_focal.output;

  const auto bad_preset = RunCpfloc("localize --model " + model + " --queries " + queries +
                              " --features " + features + " --out " + out + " --preset nowhere");
  EXPECT_NE(bad_preset.exit_code, 0);
  EXPECT_NE(bad_preset.output.find("nowhere"), std::string::npos) << bad_preset.output;

  const auto sf0 = RunCpfloc("localize --model " + model + " --queries " + queries + " --features " +
                       features + " --out " + out + " --preset sf0");
  EXPECT_NE(sf0.exit_code, 0);
  EXPECT_NE(sf0.output.find("signature_bits"), std::string::npos) << sf0.output;

  const std::string missing = OutputDir() + "/no_such_model.cpfm";
  const auto no_model = RunCpfloc("localize --model " + Quote(missing) + " --queries " + queries +
                            " --features " + features + " --out " + out);
  EXPECT_NE(no_model.exit_code, 0);
  EXPECT_NE(no_model.output.find("no_such_model.cpfm"), std::string::npos) << no_model.output;

  const auto no_features = RunCpfloc("localize --model " + model + " --queries " + queries +
                               " --features " + Quote(OutputDir() + "/nothing.db") + " --out " + out);
  EXPECT_NE(no_features.exit_code, 0);
  EXPECT_NE(no_features.output.find("nothing.db"), std::string::npos) << no_features.output;
}

}  // namespace
}  // namespace cpfloc::testing

namespace cpfloc::testing {
namespace {

// A corrupted model (one flipped byte in the middle, i.e. inside a data section) is refused by
// default (checksums are verified); --no-verify-checksums is the explicit opt-out. An output
// path that cannot be written fails before any query is localized.
TEST_F(LocalizeCliTest, CorruptModelIsRefusedByDefaultAndUnwritableOutputFailsFast) {
  const std::string queries = Quote(castle_dir_ + "/queries/queries_with_intrinsics.txt");
  const std::string features = Quote(castle_dir_ + "/queries/query_features.db");
  std::string bytes = ReadBytes(castle_->path);
  ASSERT_GT(bytes.size(), 1000u);
  bytes[bytes.size() / 2] ^= 0x5a;
  const std::string corrupt = OutputDir() + "/corrupt.cpfm";
  { std::ofstream(corrupt, std::ios::binary) << bytes; }
  const auto refused = RunCpfloc("localize --model " + Quote(corrupt) + " --queries " + queries +
                                 " --features " + features + " --out " +
                                 Quote(OutputDir() + "/corrupt.txt"));
  EXPECT_NE(refused.exit_code, 0);
  EXPECT_NE(refused.output.find("DATA_LOSS"), std::string::npos) << refused.output;

  const auto unwritable = RunCpfloc("localize --model " + Quote(castle_->path) + " --queries " +
                                    queries + " --features " + features +
                                    " --out /nonexistent-dir/results.txt");
  EXPECT_NE(unwritable.exit_code, 0);
  EXPECT_NE(unwritable.output.find("/nonexistent-dir/results.txt"), std::string::npos)
      << unwritable.output;
  EXPECT_EQ(unwritable.output.find("localizing"), std::string::npos)
      << "no query should be localized: " << unwritable.output;
}

}  // namespace
}  // namespace cpfloc::testing
