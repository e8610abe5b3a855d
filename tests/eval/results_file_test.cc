#include "eval/results_file.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "eval/diagnostics_file.h"
#include "test_support/datasets.h"

namespace cpfloc::eval {
namespace {

TEST(ResultsFileTest, ParsesPosesAndFailedLines) {
  const auto entries = ParseResults(
      "# results\n"
      "q1.jpg 1 0 0 0 1 2 3\n"
      "\n"
      "# FAILED q2.jpg: geometry filter: 3 matches\n"
      "q3.jpg 0 0 0 -1 0 0 0\n",
      "res.txt");
  ASSERT_TRUE(entries.ok()) << entries.status().ToString();
  ASSERT_EQ(entries->size(), 3u);
  EXPECT_EQ((*entries)[0].name, "q1.jpg");
  EXPECT_TRUE((*entries)[0].localized);
  EXPECT_EQ((*entries)[0].cam_from_world_translation, Eigen::Vector3d(1, 2, 3));
  EXPECT_EQ((*entries)[0].line, 2u);
  EXPECT_EQ((*entries)[1].name, "q2.jpg");
  EXPECT_FALSE((*entries)[1].localized);
  EXPECT_EQ((*entries)[1].failure_reason, "geometry filter: 3 matches");
  EXPECT_EQ((*entries)[2].line, 5u);
}

void ExpectErrorAt(const std::string& contents, const std::string& where, const std::string& what) {
  const auto entries = ParseResults(contents, "res.txt");
  ASSERT_FALSE(entries.ok()) << contents;
  EXPECT_NE(entries.status().message().find(where), std::string::npos) << entries.status().message();
  EXPECT_NE(entries.status().message().find(what), std::string::npos) << entries.status().message();
}

TEST(ResultsFileTest, MalformedLinesNameTheLine) {
  ExpectErrorAt("q1 1 0 0 0 1 2 3\nq2 1 0 0 0 1 2\n", "res.txt:2", "7 fields");
  ExpectErrorAt("q1 1 0 0 zero 1 2 3\n", "res.txt:1", "qz of 'q1' is 'zero'");
  ExpectErrorAt("q1 1 0 0 0 1 nan 3\n", "res.txt:1", "ty");
  ExpectErrorAt("\n\nq1 2 0 0 0 1 2 3\n", "res.txt:3", "norm 2");
  ExpectErrorAt("q1 1 0 0 0 1 2 3\n# FAILED q1: x\n", "res.txt:2", "appears twice (first on line 1)");
  ExpectErrorAt("# FAILED : x\n", "res.txt:1", "without a query name");
}

TEST(ResultsFileTest, NoEntriesIsAnErrorNamingTheFile) {
  // An empty file (or only comments) is almost always a run that never wrote its results;
  // scoring it as "0 / 0 localized" would hide that.
  for (const std::string contents : {"", "\n\n", "# results\n# written by cpfloc\n"}) {
    const auto entries = ParseResults(contents, "res.txt");
    ASSERT_FALSE(entries.ok()) << "contents: '" << contents << "'";
    EXPECT_EQ(entries.status().code(), StatusCode::kInvalidArgument);
    EXPECT_NE(entries.status().message().find("'res.txt'"), std::string::npos)
        << entries.status().message();
    EXPECT_NE(entries.status().message().find("has no results"), std::string::npos)
        << entries.status().message();
  }
}

TEST(ResultsFileTest, MissingFileIsNotFound) {
  const auto entries = ReadResultsFile("/nonexistent/results.txt");
  ASSERT_FALSE(entries.ok());
  EXPECT_EQ(entries.status().code(), StatusCode::kNotFound);
}

TEST(DiagnosticsFileTest, ReadsInliersAndNamesBadLines) {
  const std::string dir = testing::MakeTempDir("cpfloc-eval-diag");
  const std::string path = dir + "/d.jsonl";
  {
    std::ofstream out(path);
    out << R"({"name":"q1","success":true,"num_inliers":42,"inlier_query_indices":[3,5],"timings_ms":{"total":12.5}})" << "\n";
    out << R"({"name":"q2","success":false,"error":"bad"})" << "\n";
  }
  const auto diagnostics = ReadDiagnosticsFile(path);
  ASSERT_TRUE(diagnostics.ok()) << diagnostics.status().ToString();
  ASSERT_EQ(diagnostics->size(), 2u);
  const QueryDiagnostics& q1 = diagnostics->at("q1");
  EXPECT_EQ(q1.num_inliers, 42u);
  EXPECT_EQ(q1.inlier_query_indices, (std::vector<uint32_t>{3, 5}));
  EXPECT_DOUBLE_EQ(q1.total_ms, 12.5);
  EXPECT_FALSE(diagnostics->at("q2").success);
  {
    std::ofstream out(path, std::ios::app);
    out << "{not json\n";
  }
  const auto bad = ReadDiagnosticsFile(path);
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("d.jsonl:3"), std::string::npos) << bad.status().message();
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace cpfloc::eval
