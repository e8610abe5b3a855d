// The plaintext gRPC port's accept loop, ours rather than gRPC's: gRPC 1.51's listener stops
// accepting for good after one accept4() failure such as EMFILE (issue 13), so this loop binds
// the port, accepts, and hands each connection to the grpc::Server (AddInsecureChannelFromFd).
// It caps the open connections below the descriptor limit (a connection past the cap is closed
// at once: the client sees UNAVAILABLE and retries) and backs off on accept errors instead of
// giving up or spinning. Each open connection holds two descriptors (gRPC's and the
// duplicate kept here), which the automatic cap accounts for (descriptor_limit.h).
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "util/status.h"

namespace grpc {
class Server;
}

namespace cpfloc::server {

class ConnectionListener {
 public:
  // Binds and listens on HOST:PORT (port 0: a free one). Nothing is accepted before Start().
  static StatusOr<std::unique_ptr<ConnectionListener>> Bind(const std::string& address,
                                                            size_t max_connections);
  ~ConnectionListener();  // Stop()s
  ConnectionListener(const ConnectionListener&) = delete;
  ConnectionListener& operator=(const ConnectionListener&) = delete;

  // Accepts on a thread of its own and gives the connections to `server` (started, no ports).
  void Start(grpc::Server* server);
  // Stops accepting and closes the listening socket; connections already handed over stay.
  void Stop();
  // After Stop(): ends the connections handed over that gRPC still has open (shutdown(2) both
  // ways; gRPC closes its descriptors). Their clients see the connection end: calls in transit
  // fail UNAVAILABLE, later ones reconnect and are refused. The drain's last step (see
  // LocalizationServer::Shutdown). Returns the connections ended.
  size_t ShutdownConnections();
  // Connections handed over and not yet ended (loop thread, or after Stop()).
  size_t open_connections() { return PruneEnded(); }

  const std::string& address() const { return address_; }
  int listening_fd() const { return fd_; }
  size_t max_connections() const { return max_connections_; }
  uint64_t refused_connections() const { return refused_.load(); }
  uint64_t accept_errors() const { return accept_errors_.load(); }

 private:
  ConnectionListener() = default;
  void Run(grpc::Server* server);
  // Closes the duplicates of connections that have ended (both directions shut down, which
  // gRPC does before it closes its descriptor, or the peer gone); returns those left.
  size_t PruneEnded();

  int fd_ = -1;
  int wake_[2] = {-1, -1};  // a pipe: Stop() wakes the loop
  std::string address_;
  size_t max_connections_ = 0;
  // A duplicate of every connection handed over (loop thread only until Stop()). gRPC owns the
  // original and closes it on its own threads, when the number may at once be reused: any
  // system call on that number from here races with gRPC (ThreadSanitizer reported fstat
  // against gRPC's close). The duplicate is ours, so the socket can be polled and shut down.
  std::vector<int> handed_over_;
  std::atomic<uint64_t> refused_{0};
  std::atomic<uint64_t> accept_errors_{0};
  std::thread thread_;
};

}  // namespace cpfloc::server
