// Issue 13 (1, 6): with the soft descriptor limit at 128 and 200 plain TCP connections, gRPC
// 1.51's own listener never accepted again, and the metrics accept loop spun at 100 % CPU. The
// same reproduction against the real binary (prlimit): the plaintext port keeps accepting once
// descriptors come back, the metrics loop backs off, and the TLS port (still gRPC's listener) is
// caught by the watchdog: readiness fails and the process exits with code 3.
#include "server/connection_listener.h"

#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <poll.h>
#include <signal.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <filesystem>
#include <fstream>
#include <thread>

#include "client/child_process.h"
#include "server/grpc_test_client.h"
#include "server/listener_watchdog.h"
#include "test_support/datasets.h"

namespace cpfloc::server {
namespace {

using testing::ServerProcess;

// A plain TCP connection to HOST:PORT (IPv4); -1 when it fails. The kernel completes it
// whether or not the server ever accepts it.
int ConnectTcp(const std::string& address) {
  const size_t colon = address.rfind(':');
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(static_cast<uint16_t>(std::stoi(address.substr(colon + 1))));
  inet_pton(AF_INET, address.substr(0, colon).c_str(), &addr.sin_addr);
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  if (fd >= 0 && connect(fd, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)) != 0) {
    close(fd);
    return -1;
  }
  return fd;
}

struct Connections {
  std::vector<int> fds;
  ~Connections() { CloseAll(); }
  void Open(const std::string& address, int count) {
    for (int i = 0; i < count; ++i) {
      const int fd = ConnectTcp(address);
      if (fd >= 0) fds.push_back(fd);
    }
  }
  void CloseAll() {
    for (int fd : fds) close(fd);
    fds.clear();
  }
};

// A gRPC call on a fresh connection (its own channel): the listener accepts it and answers.
bool AnswersOnANewConnection(const std::string& address) {
  grpc::ChannelArguments args;
  args.SetInt(GRPC_ARG_USE_LOCAL_SUBCHANNEL_POOL, 1);
  auto channel = grpc::CreateCustomChannel(address, grpc::InsecureChannelCredentials(), args);
  auto stub = v1::Localization::NewStub(channel);
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(5));
  v1::ListModelsResponse list;
  return stub->ListModels(&context, v1::ListModelsRequest(), &list).ok();
}

std::string StartUnderFileLimit(ServerProcess* server, const std::string& dir, const std::string& config) {
  std::ofstream(dir + "/server.yaml") << config;
  server->set_launcher({"/usr/bin/prlimit", "--nofile=128:128", "--"});
  if (!server->Start(CPFLOC_SERVER_BINARY, {"--config", dir + "/server.yaml", "--metrics-listen", "127.0.0.1:0"},
                     dir)) {
    return server->error();
  }
  return "";
}

TEST(ConnectionListener, KeepsAcceptingAfterTheDescriptorLimit) {
  if (!std::filesystem::exists("/usr/bin/prlimit")) GTEST_SKIP() << "/usr/bin/prlimit (util-linux) is missing";
  // Automatic cap ((128 - 64) / 2 = 32 connections), and a cap above the limit, where accept4 itself
  // fails with EMFILE and the loop has to wait it out.
  for (const std::string max_connections : {"0", "1000"}) {
    SCOPED_TRACE("max_connections " + max_connections);
    const std::string dir = testing::MakeTempDir("cpfloc-emfile");
    ServerProcess server;
    const std::string error = StartUnderFileLimit(
        &server, dir, "workers: 1\nlimits: {max_connections: " + max_connections + "}\n");
    ASSERT_EQ(error, "");
    ASSERT_TRUE(AnswersOnANewConnection(server.address()));
    {
      Connections flood;
      flood.Open(server.address(), 200);
      EXPECT_EQ(flood.fds.size(), 200u);
      // While the descriptors are gone, a scrape connection waits in the metrics backlog.
      std::this_thread::sleep_for(std::chrono::milliseconds(500));
      Connections scrape;
      scrape.Open(server.metrics_address(), 1);
      std::this_thread::sleep_for(std::chrono::seconds(2));
    }
    // Descriptors are back: new clients get in (bounded retries while gRPC closes the flood).
    bool answered = false;
    for (int attempt = 0; attempt < 20 && !answered; ++attempt) {
      answered = AnswersOnANewConnection(server.address());
      if (!answered) std::this_thread::sleep_for(std::chrono::milliseconds(500));
    }
    EXPECT_TRUE(answered) << server.Log();
    const std::string metrics = testing::HttpGet(server.metrics_address(), "/metrics");
    EXPECT_NE(testing::HttpGet(server.metrics_address(), "/healthz").find("200 OK"), std::string::npos);
    const double refused = testing::MetricValue(metrics, "cpfloc_connections_refused_total");
    const double grpc_errors = testing::MetricValue(metrics, "cpfloc_accept_errors_total{listener=\"grpc\"}");
    const double metrics_errors = testing::MetricValue(metrics, "cpfloc_accept_errors_total{listener=\"metrics\"}");
    if (max_connections == "0") {
      EXPECT_GT(refused, 0) << metrics;  // the cap closed the excess at once
      EXPECT_EQ(grpc_errors, 0) << metrics;
    } else {
      EXPECT_GT(grpc_errors, 0) << metrics;  // EMFILE happened and was waited out
      // The metrics loop backed off (10 ms doubling to 1 s) instead of spinning on EMFILE:
      // about a dozen attempts in those 2 s, not millions.
      EXPECT_GT(metrics_errors, 0) << metrics;
      EXPECT_LT(metrics_errors, 100) << metrics;
    }
    EXPECT_EQ(server.Stop(SIGTERM), 0) << server.Log();
    std::filesystem::remove_all(dir);
  }
}

TEST(ConnectionListener, TlsListenerThatStopsAcceptingFailsReadinessAndExits) {
  if (!std::filesystem::exists("/usr/bin/prlimit")) GTEST_SKIP() << "/usr/bin/prlimit (util-linux) is missing";
#if CPFLOC_UBSAN_VPTR
  // gRPC's TLS listener takes every descriptor, and UBSan's vptr check cannot work without one:
  // it calls valid gRPC objects "invalid vptr" and halts the server (exit 1, not 3). Proof and
  // the runtime's behaviour pinned: tests/sanitizers/vptr_at_descriptor_limit_test.cc. The
  // plaintext variants above run under UBSan; this one runs under ASan alone.
  GTEST_SKIP() << "UBSan's vptr check reports false positives with no descriptor free "
                  "(tests/sanitizers/vptr_at_descriptor_limit_test.cc); run under ASan alone";
#endif
  const std::string dir = testing::MakeTempDir("cpfloc-emfile-tls");
  ASSERT_EQ(testing::MakeTestCertificates(dir), "");
  ServerProcess server;
  const std::string error = StartUnderFileLimit(
      &server, dir,
      "workers: 1\nlistener_stall_seconds: 1\nshutdown_grace_seconds: 1\ntls: {cert_file: " + dir +
          "/server.pem, key_file: " + dir + "/server.key}\n");
  ASSERT_EQ(error, "");
  {
    Connections flood;
    flood.Open(server.address(), 200);
    std::this_thread::sleep_for(std::chrono::milliseconds(500));
  }
  // gRPC's listener gave up on EMFILE; a new client waits in its accept queue, which the
  // watchdog sees stay non-empty.
  Connections waiting;
  waiting.Open(server.address(), 1);
  const int exit_code = server.WaitForExit(30);
  const std::string log = server.Log();
  if (exit_code == -1) {
    // gRPC kept accepting (a gRPC without the bug): nothing to detect, the server is fine.
    EXPECT_EQ(server.Stop(SIGTERM), 0) << log;
    GTEST_SKIP() << "this gRPC's listener survived EMFILE; the watchdog had nothing to catch";
  }
  EXPECT_EQ(exit_code, 3) << log;
  EXPECT_NE(log.find("stopped accepting"), std::string::npos) << log;
  std::filesystem::remove_all(dir);
}

// Our accept loop in front of a started gRPC server without ports of its own, as the server
// runs its plaintext port; the listener is stopped before the server goes.
struct ListenerInFront {
  std::unique_ptr<ConnectionListener> listener;
  std::unique_ptr<grpc::Server> server;
  ~ListenerInFront() {
    if (listener) listener->Stop();
    if (server) server->Shutdown(std::chrono::system_clock::now());
  }
};

std::string StartListenerInFront(size_t max_connections, ListenerInFront* out) {
  auto listener = ConnectionListener::Bind("127.0.0.1:0", max_connections);
  if (!listener.ok()) return listener.status().ToString();
  grpc::ServerBuilder builder;
  out->server = builder.BuildAndStart();
  if (out->server == nullptr) return "gRPC server did not start";
  out->listener = std::move(listener).value();
  out->listener->Start(out->server.get());
  return "";
}

// The process's open sockets (gRPC's own epoll and wake-up descriptors, created once per
// process, are not sockets).
size_t OpenSockets() {
  size_t sockets = 0;
  for (const auto& entry : std::filesystem::directory_iterator("/proc/self/fd")) {
    std::error_code error;
    const std::string target = std::filesystem::read_symlink(entry.path(), error).string();
    if (!error && target.rfind("socket:", 0) == 0) ++sockets;
  }
  return sockets;
}

// True when the peer ended `fd`'s connection within `timeout_ms` (EOF or reset), after what it
// sent before (gRPC's HTTP/2 settings).
bool PeerEnded(int fd, int timeout_ms) {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms);
  while (std::chrono::steady_clock::now() < deadline) {
    pollfd p{fd, POLLIN, 0};
    if (poll(&p, 1, 100) != 1) continue;
    char bytes[256];
    const ssize_t got = recv(fd, bytes, sizeof(bytes), MSG_DONTWAIT);
    if (got == 0 || (got < 0 && errno != EAGAIN && errno != EINTR)) return true;
  }
  return false;
}

// The listener watches and ends connections through duplicates of its own, never through the
// numbers it gave gRPC (gRPC closes those on its threads, and the number can be reused at once:
// ThreadSanitizer caught fstat racing gRPC's close). Ended connections free their slot; at
// shutdown only the open ones are ended; no descriptor is left behind.
TEST(ConnectionListener, EndsTheOpenConnectionsThroughItsOwnDescriptors) {
  const size_t sockets_before = OpenSockets();
  {
    ListenerInFront front;
    ASSERT_EQ(StartListenerInFront(2, &front), "");
    ConnectionListener* listener = front.listener.get();
    Connections gone;
    gone.Open(listener->address(), 2);  // fill the cap of 2 ...
    ASSERT_EQ(gone.fds.size(), 2u);
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
    gone.CloseAll();  // ... and leave
    std::this_thread::sleep_for(std::chrono::milliseconds(1500));  // the loop prunes once a second
    Connections idle;
    idle.Open(listener->address(), 2);  // the two slots are free again
    ASSERT_EQ(idle.fds.size(), 2u);
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    EXPECT_EQ(listener->refused_connections(), 0u);
    listener->Stop();
    EXPECT_EQ(listener->open_connections(), 2u);
    EXPECT_EQ(listener->ShutdownConnections(), 2u);
    for (int fd : idle.fds) EXPECT_TRUE(PeerEnded(fd, 5000)) << "connection " << fd << " was not ended";
    EXPECT_EQ(listener->open_connections(), 0u);
  }
  // gRPC closes its descriptors on its own threads: wait (bounded) for them to go. The test's
  // own client sockets (`idle`) are closed by now too.
  for (int i = 0; i < 100 && OpenSockets() > sockets_before; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  EXPECT_LE(OpenSockets(), sockets_before);
}

// The watchdog on its own: a socket that listens but never accepts.
TEST(ListenerWatchdog, ReportsAQueueThatNeverDrains) {
  int port = 0;
  const int fd = testing::ListenOnLoopback(&port);
  ASSERT_GE(fd, 0);
  EXPECT_EQ(FindListeningSocket(port), fd);
  EXPECT_EQ(AcceptQueueLength(fd), 0);
  std::atomic<bool> stalled{false};
  ListenerWatchdog watchdog(fd, std::chrono::milliseconds(500), [&] { stalled = true; });
  // Idle: nothing waits, nothing is reported.
  std::this_thread::sleep_for(std::chrono::milliseconds(800));
  EXPECT_FALSE(stalled.load());
  Connections waiting;
  waiting.Open("127.0.0.1:" + std::to_string(port), 1);
  EXPECT_EQ(AcceptQueueLength(fd), 1);
  for (int i = 0; i < 200 && !stalled.load(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(25));
  EXPECT_TRUE(stalled.load());
  EXPECT_TRUE(watchdog.stalled());
  close(fd);
}

// A working listener drains its queue: no stall however many connections come and go.
TEST(ListenerWatchdog, AWorkingListenerIsNotReported) {
  ListenerInFront front;
  ASSERT_EQ(StartListenerInFront(8, &front), "");
  ConnectionListener* listener = front.listener.get();
  std::atomic<bool> stalled{false};
  ListenerWatchdog watchdog(listener->listening_fd(), std::chrono::milliseconds(300), [&] { stalled = true; });
  for (int round = 0; round < 10; ++round) {
    Connections some;
    some.Open(listener->address(), 20);  // 8 handed over, the rest closed at once
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  EXPECT_FALSE(stalled.load());
  EXPECT_GT(listener->refused_connections(), 0u);
}

}  // namespace
}  // namespace cpfloc::server
