// Child processes for the end-to-end tests: run a binary to completion with its output captured
// (bounded by a timeout), and a cpfloc-server on 127.0.0.1 with an ephemeral port.
#pragma once

#include <sys/types.h>

#include <string>
#include <vector>

namespace cpfloc::testing {

struct ProcessResult {
  int exit_code = -1;  // 128 + signal when killed by one; -1 when it timed out
  std::string out;
  std::string err;
  double seconds = 0.0;
};

// Starts args (args[0] is the binary) with stdin from /dev/null and stdout / stderr written to
// the given files (empty: inherited); -1 on failure. The child is killed (SIGKILL) when the thread
// that started it ends, whatever ends it: a test process aborted by a sanitizer finding or killed
// by ctest's timeout leaves no server behind. So start long-lived children from the thread that
// owns them (the test's).
pid_t SpawnChild(const std::vector<std::string>& args, const std::string& out_path, const std::string& err_path);

// args[0] is the binary. Killed (SIGKILL) after timeout_seconds.
ProcessResult RunProcess(const std::vector<std::string>& args, double timeout_seconds);

// A throw-away CA (DIR/ca.pem), a server certificate for 127.0.0.1 / localhost
// (DIR/server.pem, server.key) and a client certificate (DIR/client.pem, client.key), made with
// the openssl command; empty on success, else what failed.
std::string MakeTestCertificates(const std::string& dir);

class ServerProcess {
 public:
  ServerProcess() = default;
  ServerProcess(const ServerProcess&) = delete;
  ServerProcess& operator=(const ServerProcess&) = delete;
  ~ServerProcess();

  // cpfloc-server --listen LISTEN --port-file DIR/ports.txt ARGS...; its log goes to
  // DIR/server.log. False (with `error` set) when it did not write its port file within 20 s.
  bool Start(const std::string& binary, const std::vector<std::string>& args, const std::string& dir,
             const std::string& listen = "127.0.0.1:0");
  // Sends `signal` and waits up to 20 s: the exit code, or -1 when it had to be killed.
  int Stop(int signal);
  // Waits up to `seconds` for the server to exit by itself: its exit code, or -1 (still running).
  int WaitForExit(double seconds);

  // Words run before the binary (e.g. {"/usr/bin/prlimit", "--nofile=128:128", "--"}).
  void set_launcher(std::vector<std::string> launcher) { launcher_ = std::move(launcher); }
  pid_t pid() const { return pid_; }

  const std::string& address() const { return address_; }
  // Lines 2 and 3 of the port file; empty when that listener is off.
  const std::string& metrics_address() const { return metrics_address_; }
  const std::string& admin_address() const { return admin_address_; }
  const std::string& error() const { return error_; }
  std::string Log() const;

 private:
  bool Reap(int* exit_code);
  pid_t pid_ = -1;
  std::string address_, metrics_address_, admin_address_;
  std::vector<std::string> launcher_;
  std::string log_path_;
  std::string error_;
};

}  // namespace cpfloc::testing
