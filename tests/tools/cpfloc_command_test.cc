// The cpfloc command line as a person or a script uses it (issue 13): every --json command
// prints only JSON on stdout (logs go to stderr), --words above its maximum is refused, and a
// build that is killed or runs out of space leaves no model at --out.
#include <gtest/gtest.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>
#include <nlohmann/json.hpp>
#include <thread>

#include "client/child_process.h"
#include "test_support/datasets.h"

extern char** environ;

namespace cpfloc::testing {
namespace {

namespace fs = std::filesystem;

ProcessResult Cpfloc(std::vector<std::string> args, double timeout = 300) {
  args.insert(args.begin(), CPFLOC_BINARY);
  return RunProcess(args, timeout);
}

std::vector<std::string> BuildArgs(const std::string& dataset, const std::string& out) {
  return {"build", "--sparse", dataset + "/map", "--database", dataset + "/map/database.db", "--out", out};
}

// Files in `dir` whose name starts with `prefix`.
std::vector<std::string> FilesStartingWith(const std::string& dir, const std::string& prefix) {
  std::vector<std::string> out;
  for (const auto& entry : fs::directory_iterator(dir)) {
    const std::string name = entry.path().filename().string();
    if (name.rfind(prefix, 0) == 0) out.push_back(name);
  }
  return out;
}

void ExpectOnlyJson(const ProcessResult& run, const std::string& what) {
  EXPECT_EQ(run.exit_code, 0) << what << ": " << run.err;
  const nlohmann::json parsed = nlohmann::json::parse(run.out, nullptr, false);
  EXPECT_FALSE(parsed.is_discarded()) << what << " printed more than JSON on stdout:\n" << run.out;
}

TEST(CpflocCommand, JsonCommandsPrintOnlyJsonOnStdout) {
  CPFLOC_REQUIRE_DATASET(dataset, "strecha_castle_p30");
  const std::string dir = MakeTempDir("cpfloc-json");
  const std::string model = dir + "/castle.cpfm";
  std::vector<std::string> build = BuildArgs(dataset, model);
  build.push_back("--json");
  const ProcessResult built = Cpfloc(build);
  ExpectOnlyJson(built, "build --json");
  EXPECT_FALSE(built.err.empty()) << "the build's log lines belong on stderr";
  ExpectOnlyJson(Cpfloc({"inspect", model, "--json", "--verify"}), "inspect --json");
  const std::string queries = dataset + "/queries/queries_with_intrinsics.txt";
  const std::string features = dataset + "/queries/query_features.db";
  const std::string reference = dataset + "/queries/reference_poses.txt";
  const ProcessResult localized =
      Cpfloc({"localize", "--model", model, "--queries", queries, "--features", features, "--out", dir + "/results.txt"});
  ASSERT_EQ(localized.exit_code, 0) << localized.err;
  ExpectOnlyJson(Cpfloc({"eval", "--results", dir + "/results.txt", "--reference", reference, "--json"}), "eval --json");
  ExpectOnlyJson(Cpfloc({"compare", "--model", model, "--sparse", dataset + "/map", "--database",
                         dataset + "/map/database.db", "--queries", queries, "--features", features, "--reference",
                         reference, "--json"}),
                 "compare --json");
  fs::remove_all(dir);
}

TEST(CpflocCommand, BuildRefusesMoreWordsThanItsMaximum) {
  CPFLOC_REQUIRE_DATASET(dataset, "strecha_castle_p30");
  const std::string dir = MakeTempDir("cpfloc-words");
  std::vector<std::string> args = BuildArgs(dataset, dir + "/m.cpfm");
  args.insert(args.end(), {"--words", "100000000"});
  const ProcessResult run = Cpfloc(args, 60);
  EXPECT_EQ(run.exit_code, 1) << run.err;
  EXPECT_NE(run.err.find("num_words is 100000000 (--words)"), std::string::npos) << run.err;
  EXPECT_NE(run.err.find("[2, 100000]"), std::string::npos) << run.err;
  EXPECT_LT(run.seconds, 30.0) << "refused before any work";
  EXPECT_FALSE(fs::exists(dir + "/m.cpfm"));
  fs::remove_all(dir);
}

// SIGKILL at several moments of a build: never a model (partial or not) at --out; the temporary
// file a kill leaves is removed by the next build to the same path.
TEST(CpflocCommand, KilledBuildLeavesNoModelAtOut) {
  CPFLOC_REQUIRE_DATASET(dataset, "strecha_castle_p30");
  const std::string dir = MakeTempDir("cpfloc-kill");
  const std::string out = dir + "/castle.cpfm";
  std::vector<std::string> args = BuildArgs(dataset, out);
  args.insert(args.begin(), CPFLOC_BINARY);
  args.insert(args.end(), {"-q"});
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  int killed = 0;
  for (const int delay_ms : {200, 600, 1200, 2500, 4000}) {
    pid_t pid = -1;
    ASSERT_EQ(posix_spawn(&pid, argv[0], nullptr, nullptr, argv.data(), environ), 0);
    std::this_thread::sleep_for(std::chrono::milliseconds(delay_ms));
    kill(pid, SIGKILL);
    int status = 0;
    waitpid(pid, &status, 0);
    if (WIFSIGNALED(status)) {
      ++killed;
      EXPECT_FALSE(fs::exists(out)) << "a build killed after " << delay_ms << " ms left " << out;
    } else {
      fs::remove(out);  // it finished first: nothing to check at this delay
    }
  }
  EXPECT_GT(killed, 0) << "every build finished before its SIGKILL";
  const ProcessResult rebuilt = Cpfloc({args.begin() + 1, args.end()});
  EXPECT_EQ(rebuilt.exit_code, 0) << rebuilt.err;
  EXPECT_TRUE(fs::exists(out));
  EXPECT_EQ(FilesStartingWith(dir, "castle.cpfm.tmp-"), std::vector<std::string>{}) << "stale temporary files";
  EXPECT_EQ(Cpfloc({"inspect", out, "--verify"}).exit_code, 0);
  fs::remove_all(dir);
}

// Disk full during the write (a 256 KB file-size limit: the castle model is ~5 MB): a clear error
// naming the file, exit 1, and neither the model nor its temporary file left behind.
TEST(CpflocCommand, BuildOutOfSpaceFailsCleanly) {
  CPFLOC_REQUIRE_DATASET(dataset, "strecha_castle_p30");
  if (!fs::exists("/usr/bin/prlimit")) GTEST_SKIP() << "/usr/bin/prlimit (util-linux) is missing";
  const std::string dir = MakeTempDir("cpfloc-full");
  const std::string out = dir + "/castle.cpfm";
  std::vector<std::string> args = {"/usr/bin/prlimit", "--fsize=262144", "--", CPFLOC_BINARY};
  for (const std::string& a : BuildArgs(dataset, out)) args.push_back(a);
  const ProcessResult run = RunProcess(args, 300);
  EXPECT_EQ(run.exit_code, 1) << run.err;
  EXPECT_NE(run.err.find(out), std::string::npos) << run.err;
  EXPECT_NE(run.err.find("File too large"), std::string::npos) << run.err;
  EXPECT_FALSE(fs::exists(out));
  EXPECT_EQ(FilesStartingWith(dir, "castle.cpfm.tmp-"), std::vector<std::string>{});
  fs::remove_all(dir);
}

}  // namespace
}  // namespace cpfloc::testing
