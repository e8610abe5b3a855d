// Notices a gRPC listener that stopped accepting: connections then wait in the kernel's accept
// queue, which a working accept loop empties within milliseconds. The watchdog samples the
// queue of the listening socket (TCP_INFO) four times a second and reports a stall once it has
// been non-empty for `stall_seconds` without a break. The server then fails its readiness and
// exits non-zero, so that its supervisor restarts it (issue 13: gRPC 1.51's own listener dies
// after one EMFILE; the TLS port still uses it).
#pragma once

#include <chrono>
#include <condition_variable>
#include <functional>
#include <mutex>
#include <thread>

namespace cpfloc::server {

// The listening TCP socket bound to `port` among this process's descriptors, or -1.
int FindListeningSocket(int port);

// Connections waiting in the accept queue of listening socket `fd`, or -1 when it cannot be read.
int AcceptQueueLength(int fd);

class ListenerWatchdog {
 public:
  // `fd` is duplicated, so the watchdog keeps seeing the socket whatever its owner does.
  ListenerWatchdog(int fd, std::chrono::milliseconds stall, std::function<void()> on_stall);
  ~ListenerWatchdog();
  ListenerWatchdog(const ListenerWatchdog&) = delete;
  ListenerWatchdog& operator=(const ListenerWatchdog&) = delete;

  bool stalled() const;

 private:
  void Run();

  int fd_;
  std::chrono::milliseconds stall_;
  std::function<void()> on_stall_;
  mutable std::mutex mutex_;
  std::condition_variable wake_;
  bool stop_ = false;
  bool stalled_ = false;
  std::thread thread_;
};

}  // namespace cpfloc::server
