#include "client/results_file.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "colmap/pose_file.h"
#include "test_support/datasets.h"

namespace cpfloc::client {
namespace {

std::string ReadAll(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

TEST(ResultsFile, BenchmarkFormatWithFailedLinesReadableByPoseFileReader) {
  const std::string dir = testing::MakeTempDir("cpfloc-client-results");
  std::vector<QueryOutcome> outcomes(3);
  outcomes[0].name = "a.jpg";
  outcomes[0].result.success = true;
  outcomes[0].result.cam_from_world_rotation = Eigen::Quaterniond(Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitY()));
  outcomes[0].result.cam_from_world_translation = Eigen::Vector3d(1.0 / 3.0, -2, 1e-9);
  outcomes[1].name = "b.jpg";
  outcomes[1].result.success = false;
  outcomes[1].result.failure_reason = "final pose: 4 inliers < 12";
  outcomes[2].name = "c.jpg";
  outcomes[2].error = UnavailableError("server down");
  const std::string path = dir + "/results.txt";
  ASSERT_TRUE(WriteResultsFile(outcomes, path).ok());
  const std::string text = ReadAll(path);
  EXPECT_NE(text.find("# FAILED b.jpg: final pose: 4 inliers < 12\n"), std::string::npos) << text;
  EXPECT_NE(text.find("# FAILED c.jpg: UNAVAILABLE: server down\n"), std::string::npos) << text;
  EXPECT_FALSE(std::filesystem::exists(path + ".tmp"));

  auto poses = colmap::ReadPoseFile(path);
  ASSERT_TRUE(poses.ok()) << poses.status().ToString();
  ASSERT_EQ(poses->size(), 1u);
  EXPECT_EQ((*poses)[0].name, "a.jpg");
  EXPECT_TRUE((*poses)[0].cam_from_world_rotation.isApprox(outcomes[0].result.cam_from_world_rotation, 1e-15));
  EXPECT_EQ((*poses)[0].cam_from_world_translation, outcomes[0].result.cam_from_world_translation);  // round trip

  const std::string diagnostics = dir + "/diag.jsonl";
  ASSERT_TRUE(WriteDiagnosticsFile(outcomes, diagnostics).ok());
  std::ifstream in(diagnostics);
  std::string line;
  int lines = 0;
  while (std::getline(in, line)) {
    const auto j = nlohmann::json::parse(line);
    EXPECT_EQ(j["name"], outcomes[lines].name);
    EXPECT_EQ(j["success"].get<bool>(), lines == 0);
    // Answered queries carry the latency under the key `cpfloc eval --diagnostics` reads.
    EXPECT_EQ(j.contains("timings_ms"), lines != 2) << line;
    ++lines;
  }
  EXPECT_EQ(lines, 3);
  std::filesystem::remove_all(dir);
}

TEST(ResultsFile, UnwritablePathIsNamed) {
  const Status status = WriteResultsFile({}, "/nonexistent-dir/results.txt");
  ASSERT_FALSE(status.ok());
  EXPECT_EQ(status.code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(status.message().find("/nonexistent-dir/results.txt"), std::string::npos);
}

}  // namespace
}  // namespace cpfloc::client
