#include "client/child_process.h"

#include <fcntl.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <thread>

namespace cpfloc::testing {

namespace {

std::string ReadFile(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

int DecodeWaitStatus(int status) {
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}

}  // namespace

pid_t SpawnChild(const std::vector<std::string>& args, const std::string& out_path, const std::string& err_path) {
  // Everything the child needs is prepared before fork(): after it, in a multi-threaded parent,
  // only async-signal-safe calls until execv.
  std::vector<std::string> copy = args;
  std::vector<char*> argv;
  for (auto& a : copy) argv.push_back(a.data());
  argv.push_back(nullptr);
  const pid_t parent = getpid();
  const pid_t pid = fork();
  if (pid != 0) return pid;  // the parent (-1 when fork failed)
  // posix_spawn cannot ask for this: the kernel kills the child when the starting thread ends.
  // A parent that died before the request is seen by getppid().
  if (prctl(PR_SET_PDEATHSIG, SIGKILL) != 0 || getppid() != parent) _exit(127);
  const int in = open("/dev/null", O_RDONLY | O_CLOEXEC);  // dup2 clears CLOEXEC on the copy
  if (in < 0 || dup2(in, STDIN_FILENO) < 0) _exit(127);
  const std::pair<int, const std::string*> outputs[] = {{STDOUT_FILENO, &out_path}, {STDERR_FILENO, &err_path}};
  for (const auto& [fd, path] : outputs) {
    if (path->empty()) continue;
    const int file = open(path->c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
    if (file < 0 || dup2(file, fd) < 0) _exit(127);
  }
  execv(argv[0], argv.data());
  _exit(127);
}

ProcessResult RunProcess(const std::vector<std::string>& args, double timeout_seconds) {
  ProcessResult result;
  char dir_template[] = "/tmp/cpfloc-client-run-XXXXXX";
  const char* dir = mkdtemp(dir_template);
  if (dir == nullptr) {
    result.err = "mkdtemp failed";
    return result;
  }
  const std::string out_path = std::string(dir) + "/out", err_path = std::string(dir) + "/err";
  const auto start = std::chrono::steady_clock::now();
  const pid_t pid = SpawnChild(args, out_path, err_path);
  if (pid < 0) {
    result.err = "cannot start " + args[0];
    return result;
  }
  const auto deadline = start + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                    std::chrono::duration<double>(timeout_seconds));
  int status = 0;
  for (;;) {
    const pid_t done = waitpid(pid, &status, WNOHANG);
    if (done == pid) {
      result.exit_code = DecodeWaitStatus(status);
      break;
    }
    if (std::chrono::steady_clock::now() > deadline) {
      kill(pid, SIGKILL);
      waitpid(pid, &status, 0);
      result.exit_code = -1;
      break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  result.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  result.out = ReadFile(out_path);
  result.err = ReadFile(err_path);
  std::remove(out_path.c_str());
  std::remove(err_path.c_str());
  rmdir(dir);
  return result;
}

ServerProcess::~ServerProcess() {
  if (pid_ > 0) {
    kill(pid_, SIGKILL);
    waitpid(pid_, nullptr, 0);
  }
}

bool ServerProcess::Reap(int* exit_code) {
  int status = 0;
  if (pid_ <= 0 || waitpid(pid_, &status, WNOHANG) != pid_) return false;
  pid_ = -1;
  *exit_code = DecodeWaitStatus(status);
  return true;
}

bool ServerProcess::Start(const std::string& binary, const std::vector<std::string>& args, const std::string& dir,
                          const std::string& listen) {
  const std::string port_file = dir + "/ports.txt";
  log_path_ = dir + "/server.log";
  std::vector<std::string> argv = launcher_;
  argv.insert(argv.end(), {binary, "--listen", listen, "--port-file", port_file});
  argv.insert(argv.end(), args.begin(), args.end());
  pid_ = SpawnChild(argv, log_path_, log_path_ + ".err");
  if (pid_ < 0) {
    error_ = "cannot start " + binary;
    return false;
  }
  for (int i = 0; i < 2000; ++i) {
    std::ifstream in(port_file);
    if (in && std::getline(in, address_) && !address_.empty()) {
      // The file is written whole and renamed: the other lines are there too.
      std::getline(in, metrics_address_);
      std::getline(in, admin_address_);
      return true;
    }
    int exit_code = 0;
    if (Reap(&exit_code)) {
      error_ = "cpfloc-server exited with " + std::to_string(exit_code) + ": " + Log();
      return false;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  error_ = "cpfloc-server wrote no port file within 20 s: " + Log();
  return false;
}

int ServerProcess::Stop(int signal) {
  if (pid_ <= 0) return -1;
  kill(pid_, signal);
  int exit_code = -1;
  for (int i = 0; i < 2000; ++i) {
    if (Reap(&exit_code)) return exit_code;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  kill(pid_, SIGKILL);
  waitpid(pid_, nullptr, 0);
  pid_ = -1;
  return -1;
}

// A throw-away CA, a server certificate for 127.0.0.1 / localhost and two client certificates,
// made with the openssl command; empty on success, else what failed.
std::string MakeTestCertificates(const std::string& dir) {
  const std::string openssl = "/usr/bin/openssl";  // Debian's package (scripts/install_deps.sh)
  if (!std::filesystem::exists(openssl)) return openssl + " is missing: apt-get install openssl";
  const std::string ec = "ec", curve = "ec_paramgen_curve:prime256v1";
  std::ofstream(dir + "/san.ext") << "subjectAltName=IP:127.0.0.1,DNS:localhost\n";
  const std::vector<std::vector<std::string>> steps = {
      {openssl, "req", "-x509", "-newkey", ec, "-pkeyopt", curve, "-nodes", "-keyout", dir + "/ca.key",
       "-out", dir + "/ca.pem", "-days", "2", "-subj", "/CN=cpfloc-test-ca"},
      {openssl, "req", "-newkey", ec, "-pkeyopt", curve, "-nodes", "-keyout", dir + "/server.key", "-out",
       dir + "/server.csr", "-subj", "/CN=localhost"},
      {openssl, "x509", "-req", "-in", dir + "/server.csr", "-CA", dir + "/ca.pem", "-CAkey", dir + "/ca.key",
       "-CAcreateserial", "-out", dir + "/server.pem", "-days", "2", "-extfile", dir + "/san.ext"},
      {openssl, "req", "-newkey", ec, "-pkeyopt", curve, "-nodes", "-keyout", dir + "/client.key", "-out",
       dir + "/client.csr", "-subj", "/CN=cpfloc-test-client"},
      {openssl, "x509", "-req", "-in", dir + "/client.csr", "-CA", dir + "/ca.pem", "-CAkey", dir + "/ca.key",
       "-CAcreateserial", "-out", dir + "/client.pem", "-days", "2"},
      // A second client signed by the same CA, with another subject.
      {openssl, "req", "-newkey", ec, "-pkeyopt", curve, "-nodes", "-keyout", dir + "/other.key", "-out",
       dir + "/other.csr", "-subj", "/CN=cpfloc-other-client"},
      {openssl, "x509", "-req", "-in", dir + "/other.csr", "-CA", dir + "/ca.pem", "-CAkey", dir + "/ca.key",
       "-CAcreateserial", "-out", dir + "/other.pem", "-days", "2"}};
  for (const auto& step : steps) {
    const ProcessResult made = RunProcess(step, 60.0);
    if (made.exit_code != 0) return step[1] + " failed: " + made.err;
  }
  return "";
}

int ServerProcess::WaitForExit(double seconds) {
  int exit_code = -1;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                                              std::chrono::duration<double>(seconds));
  while (std::chrono::steady_clock::now() < deadline) {
    if (Reap(&exit_code)) return exit_code;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return -1;
}

std::string ServerProcess::Log() const { return ReadFile(log_path_) + ReadFile(log_path_ + ".err"); }

}  // namespace cpfloc::testing
