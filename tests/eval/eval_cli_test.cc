// `cpfloc eval` end to end on small hand-written files: the numbers, and errors naming the line.
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "test_support/datasets.h"

namespace cpfloc {
namespace {

std::string RunCommand(const std::string& command, int* exit_code) {
  std::string output;
  FILE* pipe = popen((command + " 2>&1").c_str(), "r");
  if (pipe == nullptr) return output;
  char buffer[4096];
  while (size_t n = fread(buffer, 1, sizeof(buffer), pipe)) output.append(buffer, n);
  const int status = pclose(pipe);
  *exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return output;
}

class EvalCliTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = testing::MakeTempDir("cpfloc-eval-cli");
    // References at the origin; t = -R C with R = identity, so t = -C.
    std::ofstream(dir_ + "/ref.txt") << "a 1 0 0 0 0 0 0\nb 1 0 0 0 0 0 0\nc 1 0 0 0 0 0 0\n";
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  std::string Eval(const std::string& results, const std::string& extra, int* exit_code) {
    std::ofstream(dir_ + "/res.txt") << results;
    return RunCommand(std::string(CPFLOC_BINARY) + " eval --results " + dir_ + "/res.txt --reference " +
                   dir_ + "/ref.txt " + extra,
               exit_code);
  }
  std::string dir_;
};

TEST_F(EvalCliTest, JsonCarriesTheErrors) {
  int code = -1;
  // a: centre (0.3, 0.4, 0) -> 0.5 m; b: 0.1 m; c failed.
  const std::string out = Eval("a 1 0 0 0 -0.3 -0.4 0\nb 1 0 0 0 0 0 -0.1\n# FAILED c: no pose\n",
                               "--json --plots " + dir_ + "/plots", &code);
  ASSERT_EQ(code, 0) << out;
  const auto j = nlohmann::json::parse(out, nullptr, false);
  ASSERT_FALSE(j.is_discarded()) << out;
  const auto& e = j["evaluations"][0];
  EXPECT_EQ(e["num_queries"], 3);
  EXPECT_EQ(e["num_localized"], 2);
  EXPECT_NEAR(e["queries"][0]["position_error_m"].get<double>(), 0.5, 1e-12);
  EXPECT_NEAR(e["queries"][1]["position_error_m"].get<double>(), 0.1, 1e-12);
  EXPECT_NEAR(e["position_error_m"]["q50"].get<double>(), 0.3, 1e-12);
  EXPECT_TRUE(std::filesystem::exists(dir_ + "/plots/cumulative_position_error.png"));
}

TEST_F(EvalCliTest, BadInputNamesTheLine) {
  int code = -1;
  std::string out = Eval("a 1 0 0 0 0 0 0\nb 1 0 0 0 0 0\n", "", &code);
  EXPECT_EQ(code, 1);
  EXPECT_NE(out.find("res.txt:2"), std::string::npos) << out;
  out = Eval("a 1 0 0 0 0 0 0\n\nzzz 1 0 0 0 0 0 0\n", "", &code);
  EXPECT_EQ(code, 1);
  EXPECT_NE(out.find("res.txt:3"), std::string::npos) << out;
  EXPECT_NE(out.find("no reference pose"), std::string::npos) << out;
  std::ofstream(dir_ + "/list.txt") << "a\nb\n";
  out = Eval("a 1 0 0 0 0 0 0\nc 1 0 0 0 0 0 0\n", "--queries " + dir_ + "/list.txt", &code);
  EXPECT_EQ(code, 1);
  EXPECT_NE(out.find("res.txt:2"), std::string::npos) << out;
  EXPECT_NE(out.find("not in the query list"), std::string::npos) << out;
}

TEST_F(EvalCliTest, EmptyResultsFileFails) {
  int code = -1;
  for (const std::string results : {"", "# only comments\n\n"}) {
    const std::string out = Eval(results, "", &code);
    EXPECT_EQ(code, 1) << out;
    EXPECT_NE(out.find("res.txt' has no results"), std::string::npos) << out;
    EXPECT_EQ(out.find("0 / 0"), std::string::npos) << out;
  }
}

}  // namespace
}  // namespace cpfloc
