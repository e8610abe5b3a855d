#include "server/listener_watchdog.h"

#include <dirent.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <spdlog/spdlog.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cstdlib>
#include <string>

namespace cpfloc::server {

int FindListeningSocket(int port) {
  DIR* dir = opendir("/proc/self/fd");
  if (dir == nullptr) return -1;
  int found = -1;
  while (dirent* entry = readdir(dir)) {
    char* end = nullptr;
    const long fd = std::strtol(entry->d_name, &end, 10);
    if (end == entry->d_name || *end != '\0' || fd == dirfd(dir)) continue;
    int listening = 0;
    socklen_t length = sizeof(listening);
    if (getsockopt(static_cast<int>(fd), SOL_SOCKET, SO_ACCEPTCONN, &listening, &length) != 0 || !listening) continue;
    sockaddr_storage address{};
    socklen_t address_length = sizeof(address);
    if (getsockname(static_cast<int>(fd), reinterpret_cast<sockaddr*>(&address), &address_length) != 0) continue;
    int bound = -1;
    if (address.ss_family == AF_INET) bound = ntohs(reinterpret_cast<sockaddr_in*>(&address)->sin_port);
    if (address.ss_family == AF_INET6) bound = ntohs(reinterpret_cast<sockaddr_in6*>(&address)->sin6_port);
    if (bound == port) {
      found = static_cast<int>(fd);
      break;
    }
  }
  closedir(dir);
  return found;
}

int AcceptQueueLength(int fd) {
  tcp_info info{};
  socklen_t length = sizeof(info);
  if (getsockopt(fd, IPPROTO_TCP, TCP_INFO, &info, &length) != 0) return -1;
  // For a listening socket Linux reports the accept queue in tcpi_unacked (its limit in
  // tcpi_sacked).
  return static_cast<int>(info.tcpi_unacked);
}

ListenerWatchdog::ListenerWatchdog(int fd, std::chrono::milliseconds stall, std::function<void()> on_stall)
    : fd_(fd >= 0 ? dup(fd) : -1), stall_(stall), on_stall_(std::move(on_stall)) {
  if (fd_ >= 0) thread_ = std::thread([this] { Run(); });
}

ListenerWatchdog::~ListenerWatchdog() {
  {
    std::lock_guard lock(mutex_);
    stop_ = true;
  }
  wake_.notify_all();
  if (thread_.joinable()) thread_.join();
  if (fd_ >= 0) close(fd_);
}

bool ListenerWatchdog::stalled() const {
  std::lock_guard lock(mutex_);
  return stalled_;
}

void ListenerWatchdog::Run() {
  using Clock = std::chrono::steady_clock;
  bool waiting = false;           // the queue was non-empty at every sample since...
  Clock::time_point waiting_since{};  // ...this one
  std::unique_lock lock(mutex_);
  while (!wake_.wait_for(lock, std::chrono::milliseconds(250), [this] { return stop_; })) {
    const int queued = AcceptQueueLength(fd_);
    if (queued <= 0) {
      waiting = false;
      continue;
    }
    const auto now = Clock::now();
    if (!waiting) {
      waiting = true;
      waiting_since = now;
    }
    if (now - waiting_since < stall_) continue;
    stalled_ = true;
    spdlog::error("the gRPC listener stopped accepting: {} connection(s) waited {} ms in its accept queue",
                  queued, std::chrono::duration_cast<std::chrono::milliseconds>(now - waiting_since).count());
    lock.unlock();
    on_stall_();
    return;
  }
}

}  // namespace cpfloc::server
