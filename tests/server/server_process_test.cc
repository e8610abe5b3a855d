// The cpfloc-server binary as a child process: flags, --port-file, SIGTERM while requests are in
// flight (they complete, exit code 0) and SIGHUP with a config file.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <condition_variable>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <thread>

#include "client/child_process.h"
#include "server/castle_models.h"
#include "server/grpc_test_client.h"
#include "test_support/datasets.h"

namespace cpfloc::server {
namespace {

class ChildServer {
 public:
  // Starts the binary; false when it did not write its port file within 20 s.
  bool Start(std::vector<std::string> args, const std::string& port_file) {
    args.insert(args.begin(), CPFLOC_SERVER_BINARY);
    args.push_back("--port-file");
    args.push_back(port_file);
    pid_ = testing::SpawnChild(args, "", "");  // killed with this test process, however it ends
    if (pid_ < 0) return false;
    for (int i = 0; i < 2000; ++i) {
      std::ifstream in(port_file);
      if (in && std::getline(in, address_) && std::getline(in, metrics_address_)) return true;
      if (Reap()) return false;  // exited early
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    return false;
  }
  // The exit code after `signal`, or -1 when it did not exit within 20 s (it is then killed).
  int StopWith(int signal) {
    if (pid_ <= 0) return exit_code_;
    kill(pid_, signal);
    return Wait();
  }
  int Wait() {
    for (int i = 0; i < 2000; ++i) {
      if (pid_ <= 0 || Reap()) return exit_code_;
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    kill(pid_, SIGKILL);
    waitpid(pid_, nullptr, 0);
    pid_ = -1;
    return -1;
  }
  ~ChildServer() {
    if (pid_ > 0) {
      kill(pid_, SIGKILL);
      waitpid(pid_, nullptr, 0);
    }
  }
  pid_t pid() const { return pid_; }

  // True (and the exit code kept) once the child has exited.
  bool Reap() {
    int status = 0;
    if (pid_ <= 0 || waitpid(pid_, &status, WNOHANG) != pid_) return false;
    pid_ = -1;
    exit_code_ = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
    return true;
  }
  const std::string& address() const { return address_; }
  const std::string& metrics_address() const { return metrics_address_; }

 private:
  pid_t pid_ = -1;
  int exit_code_ = -1;
  std::string address_, metrics_address_;
};

TEST(ServerProcess, SigtermDuringLoadCompletesRequestsInFlight) {
  CPFLOC_REQUIRE_DATASET(dataset, "strecha_castle_p30");
  const auto& castle = testing::GetCastleModels(dataset);
  ASSERT_TRUE(castle.error.empty()) << castle.error;
  const std::string dir = testing::MakeTempDir("cpfloc-server-process");
  ChildServer child;
  ASSERT_TRUE(child.Start({"--listen", "127.0.0.1:0", "--metrics-listen", "127.0.0.1:0", "--workers", "1",
                           "--shutdown-grace", "10", "--model", "castle=" + castle.castle_path},
                          dir + "/ports.txt"));
  auto channel = testing::Connect(child.address());
  auto stub = v1::Localization::NewStub(channel);

  // Many requests queued behind one worker; SIGTERM once the server holds some of them. Four times
  // as many requests as must be held, so that the backlog outlasts the polling on a loaded machine.
  constexpr int kHeld = 8;
  constexpr int kRequests = 4 * kHeld;
  std::vector<v1::LocalizeRequest> requests;
  for (int i = 0; i < kRequests; ++i) {
    requests.push_back(testing::MakeLocalizeRequest(castle.loaded_queries[i % 6], "castle", std::to_string(i)));
  }
  std::vector<grpc::ClientContext> contexts(kRequests);
  std::vector<v1::LocalizeResponse> responses(kRequests);
  std::vector<grpc::Status> statuses(kRequests);
  std::mutex mutex;
  std::condition_variable done;
  int remaining = kRequests;
  for (int i = 0; i < kRequests; ++i) {
    contexts[i].set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(30));
    stub->async()->Localize(&contexts[i], &requests[i], &responses[i], [&, i](grpc::Status s) {
      std::lock_guard lock(mutex);
      statuses[i] = s;
      if (--remaining == 0) done.notify_all();
    });
  }
  // Bounded by time, not by polls: on a loaded machine the requests trickle in for a while.
  double held = 0;
  const auto poll_until = std::chrono::steady_clock::now() + std::chrono::seconds(20);
  while (held < kHeld && std::chrono::steady_clock::now() < poll_until) {
    const std::string metrics = testing::HttpGet(child.metrics_address(), "/metrics");
    held = testing::MetricValue(metrics, "cpfloc_queue_depth") +
           testing::MetricValue(metrics, "cpfloc_requests_running");
  }
  EXPECT_GE(held, kHeld) << "the requests did not queue up";
  const int exit_code = child.StopWith(SIGTERM);
  {
    std::unique_lock lock(mutex);
    done.wait_for(lock, std::chrono::seconds(30), [&] { return remaining == 0; });
  }
  EXPECT_EQ(exit_code, 0);
  int completed = 0;
  for (int i = 0; i < kRequests; ++i) {
    // Accepted requests complete; a call that reached the server as SIGTERM landed is refused
    // with UNAVAILABLE (retryable), never CANCELLED (issue 13).
    if (statuses[i].ok()) {
      ++completed;
      EXPECT_EQ(responses[i].request_id(), std::to_string(i));
    } else {
      EXPECT_EQ(statuses[i].error_code(), grpc::StatusCode::UNAVAILABLE) << statuses[i].error_message();
    }
  }
  EXPECT_GE(completed, static_cast<int>(held));
  std::filesystem::remove_all(dir);
}

TEST(ServerProcess, SighupAppliesTheConfigFile) {
  CPFLOC_REQUIRE_DATASET(dataset, "strecha_castle_p30");
  const auto& castle = testing::GetCastleModels(dataset);
  ASSERT_TRUE(castle.error.empty()) << castle.error;
  const std::string dir = testing::MakeTempDir("cpfloc-server-sighup");
  const std::string config = dir + "/server.yaml";
  auto write_config = [&](const std::string& models) {
    std::ofstream(config) << "listen: 127.0.0.1:0\nworkers: 1\nmodels:\n  list:\n" << models;
  };
  write_config("    - {name: a, path: " + castle.castle_path + "}\n");
  ChildServer child;
  ASSERT_TRUE(child.Start({"--config", config}, dir + "/ports.txt"));
  std::unique_ptr<v1::Localization::Stub> stub = v1::Localization::NewStub(testing::Connect(child.address()));
  auto names = [&] {
    grpc::ClientContext context;
    v1::ListModelsResponse list;
    std::vector<std::string> out;
    if (stub->ListModels(&context, v1::ListModelsRequest(), &list).ok()) {
      for (const auto& m : list.models()) out.push_back(m.name() + "@" + m.version());
    }
    return out;
  };
  EXPECT_EQ(names(), std::vector<std::string>{"a@1"});
  write_config("    - {name: b, path: " + castle.castle_alt_path + ", version: \"5\"}\n");
  kill(child.pid(), SIGHUP);
  std::vector<std::string> after;
  for (int i = 0; i < 500; ++i) {
    after = names();
    if (after == std::vector<std::string>{"b@5"}) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  EXPECT_EQ(after, std::vector<std::string>{"b@5"});
  // The stub's idle connection stays open: it used to hold the shutdown for gRPC's 5 s timeout
  // (issue 13); the drain now stops as soon as no call is in flight.
  const auto stop_start = std::chrono::steady_clock::now();
  EXPECT_EQ(child.StopWith(SIGINT), 0);
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - stop_start).count(), 4.0);
  std::filesystem::remove_all(dir);
}

TEST(ServerProcess, BadFlagsExitWithAnError) {
  const std::string dir = testing::MakeTempDir("cpfloc-server-flags");
  ChildServer child;
  EXPECT_FALSE(child.Start({"--listen", "127.0.0.1:0", "--model", "no-equals-sign"}, dir + "/ports.txt"));
  EXPECT_EQ(child.Wait(), 1);
  // An explicit zero is refused, not taken for "flag absent".
  for (const char* flag : {"--workers", "--max-features"}) {
    ChildServer zero;
    EXPECT_FALSE(zero.Start({"--listen", "127.0.0.1:0", flag, "0"}, dir + "/zero.txt")) << flag;
    EXPECT_EQ(zero.Wait(), 1) << flag;
  }
  ChildServer retain;
  EXPECT_FALSE(retain.Start({"--listen", "127.0.0.1:0", "--retain-freed-memory-mb", "5000"}, dir + "/r.txt"));
  EXPECT_EQ(retain.Wait(), 1);
  std::filesystem::remove_all(dir);
}

// Issue 13 (faults): the metrics port already taken at start fails the start, naming it.
TEST(ServerProcess, MetricsPortUnavailableAtStartFails) {
  int port = 0;
  const int taken = testing::ListenOnLoopback(&port);
  ASSERT_GE(taken, 0);
  const std::string metrics = "127.0.0.1:" + std::to_string(port);
  const std::string dir = testing::MakeTempDir("cpfloc-metrics-taken");
  ChildServer child;
  EXPECT_FALSE(child.Start({"--listen", "127.0.0.1:0", "--metrics-listen", metrics}, dir + "/ports.txt"));
  EXPECT_EQ(child.Wait(), 1);
  EXPECT_FALSE(std::filesystem::exists(dir + "/ports.txt")) << "no port file for a server that did not start";
  close(taken);
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace cpfloc::server
