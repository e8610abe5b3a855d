// The test harness's child processes die with the test that started them, however it ends: a
// sanitizer finding aborts the test process without running destructors, and a server it started
// must not stay behind listening.
#include "client/child_process.h"

#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <string>
#include <thread>

namespace cpfloc::testing {
namespace {

// True once `pid` has exited (gone, or a zombie nobody reaped yet); waits up to 20 s.
bool ExitsWithin20s(pid_t pid) {
  for (int i = 0; i < 2000; ++i) {
    std::ifstream stat("/proc/" + std::to_string(pid) + "/stat");
    std::string pid_field, name, state;
    if (!(stat >> pid_field >> name >> state) || state == "Z" || state == "X") return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return false;
}

// True once `pid` runs `binary` (its command line starts with it).
bool Execed(pid_t pid, const std::string& binary) {
  std::ifstream cmdline("/proc/" + std::to_string(pid) + "/cmdline");
  std::string first;
  return std::getline(cmdline, first, '\0') && first == binary;
}

TEST(SpawnChild, ChildIsKilledWhenTheStartingThreadEnds) {
  pid_t pid = -1;
  std::thread starter([&] {
    pid = SpawnChild({"/bin/sleep", "600"}, "", "");
    // The request is made between fork and exec: a thread that ended before it would not count.
    for (int i = 0; i < 2000 && pid > 0 && !Execed(pid, "/bin/sleep"); ++i) {
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
  });
  starter.join();
  ASSERT_GT(pid, 0);
  int status = 0;
  pid_t done = 0;
  for (int i = 0; i < 2000 && done == 0; ++i) {
    done = waitpid(pid, &status, WNOHANG);
    if (done == 0) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  if (done == 0) {
    kill(pid, SIGKILL);
    waitpid(pid, nullptr, 0);
  }
  ASSERT_EQ(done, pid) << "the child outlived the thread that started it";
  ASSERT_TRUE(WIFSIGNALED(status));
  EXPECT_EQ(WTERMSIG(status), SIGKILL);
}

TEST(SpawnChild, ChildDiesWithAnAbortedTestProcess) {
  const std::string pid_file = ::testing::TempDir() + "/cpfloc-spawn-child-" + std::to_string(getpid());
  // The death test's (forked) process starts a child, as a test starts a server, then aborts as a
  // sanitizer finding does (abort_on_error): no destructor runs.
  EXPECT_DEATH(
      {
        // gtest waits for its pipe to close: the pipe must not live on in the child below.
        close_range(3, ~0U, 0);
        const pid_t child = SpawnChild({"/bin/sleep", "600"}, "", "");
        std::ofstream(pid_file) << child << "\n";
        std::abort();
      },
      "");
  std::ifstream in(pid_file);
  pid_t child = -1;
  ASSERT_TRUE(in >> child) << "the aborted process wrote no pid";
  std::remove(pid_file.c_str());
  ASSERT_GT(child, 0);
  const bool exited = ExitsWithin20s(child);
  if (!exited) kill(child, SIGKILL);
  EXPECT_TRUE(exited) << "pid " << child << " outlived the aborted process that started it";
}

TEST(SpawnChild, RunsTheBinaryWithItsOutputCaptured) {
  const ProcessResult run = RunProcess({"/bin/sh", "-c", "echo out; echo err >&2; exit 3"}, 60);
  EXPECT_EQ(run.exit_code, 3);
  EXPECT_EQ(run.out, "out\n");
  EXPECT_EQ(run.err, "err\n");
}

}  // namespace
}  // namespace cpfloc::testing
