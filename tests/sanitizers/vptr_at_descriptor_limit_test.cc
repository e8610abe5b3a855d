// UBSan's vptr check at the descriptor limit (issue 13: the finding in
// ConnectionListener.TlsListenerThatStopsAcceptingFailsReadinessAndExits).
//
// The check validates an object's vtable the first time it sees its type, and to read the
// vtable safely its runtime first probes the memory by writing it into a pipe. A process with
// no free descriptor cannot make that pipe (pipe2 -> EMFILE, seen with strace), and the runtime
// then calls any valid object "invalid vptr". GCC's libubsan also initialises lazily at its
// first report and cannot open /proc/self/environ then, so no UBSAN_OPTIONS (and so no
// suppression file) applies: a suppression cannot express this, hence the narrow skip in that
// test. This test pins the runtime's behaviour: without UBSan a valid call at the limit is
// fine; with UBSan it is reported. Should a newer runtime stop reporting it, the UBSan half
// fails here: re-enable the TLS test then.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

namespace {

// Types used only in the child, so that UBSan's type cache has not seen them before the limit.
struct Shape {
  virtual ~Shape() = default;
  virtual int Corners() const { return 0; }
};
struct Square : Shape {
  int Corners() const override { return 4; }
};

__attribute__((noinline)) int CountCorners(const Shape* shape) { return shape->Corners(); }

struct ChildResult {
  int exit_code = -1;
  std::string err;
};

// Runs a valid virtual call in a child process, optionally with every descriptor in use.
ChildResult VirtualCallInChild(bool at_descriptor_limit) {
  const std::string err_path = ::testing::TempDir() + "/vptr_child_" + std::to_string(getpid()) + ".err";
  const pid_t pid = fork();
  if (pid == 0) {
    const int err = open(err_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (err < 0 || dup2(err, 2) < 0) _exit(90);
    const Shape* shape = new Square;
    if (at_descriptor_limit) {
      const rlimit limit{64, 64};
      if (setrlimit(RLIMIT_NOFILE, &limit) != 0) _exit(91);
      while (open("/dev/null", O_RDONLY) >= 0) {
      }
    }
    _exit(CountCorners(shape) == 4 ? 0 : 92);
  }
  ChildResult result;
  int status = 0;
  if (pid < 0 || waitpid(pid, &status, 0) != pid) return result;
  result.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  std::ifstream in(err_path);
  std::ostringstream text;
  text << in.rdbuf();
  result.err = text.str();
  std::filesystem::remove(err_path);
  return result;
}

TEST(VptrCheckAtDescriptorLimit, AValidCallIsFineWithFreeDescriptors) {
  const ChildResult child = VirtualCallInChild(false);
  EXPECT_EQ(child.exit_code, 0) << child.err;
  EXPECT_EQ(child.err.find("runtime error"), std::string::npos) << child.err;
}

TEST(VptrCheckAtDescriptorLimit, UbsanReportsAValidObjectOnlyWhenNoDescriptorIsFree) {
  const ChildResult child = VirtualCallInChild(true);
#if CPFLOC_UBSAN_VPTR
  EXPECT_NE(child.exit_code, 0) << child.err;
  EXPECT_NE(child.err.find("invalid vptr"), std::string::npos) << child.err;
#else
  EXPECT_EQ(child.exit_code, 0) << child.err;
  EXPECT_EQ(child.err.find("runtime error"), std::string::npos) << child.err;
#endif
}

}  // namespace
