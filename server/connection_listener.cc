#include "server/connection_listener.h"

#include <fcntl.h>
#include <netdb.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <spdlog/spdlog.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <grpcpp/server.h>
#include <grpcpp/server_posix.h>

#include "server/metrics_http_server.h"  // SplitHostPort

namespace cpfloc::server {
namespace {

std::string FormatAddress(const sockaddr_storage& address) {
  char host[NI_MAXHOST] = {0};
  char port[NI_MAXSERV] = {0};
  getnameinfo(reinterpret_cast<const sockaddr*>(&address), sizeof(address), host, sizeof(host), port,
              sizeof(port), NI_NUMERICHOST | NI_NUMERICSERV);
  const std::string h = host;
  return (h.find(':') != std::string::npos ? "[" + h + "]" : h) + ":" + port;
}

}  // namespace

StatusOr<std::unique_ptr<ConnectionListener>> ConnectionListener::Bind(const std::string& address,
                                                                       size_t max_connections) {
  std::string host;
  int port = 0;
  CPFLOC_RETURN_IF_ERROR(SplitHostPort(address, "listen", &host, &port));
  addrinfo hints{};
  hints.ai_family = AF_UNSPEC;
  hints.ai_socktype = SOCK_STREAM;
  hints.ai_flags = AI_PASSIVE | AI_NUMERICSERV;
  addrinfo* found = nullptr;
  const std::string port_text = std::to_string(port);
  const int resolved = getaddrinfo(host.empty() ? nullptr : host.c_str(), port_text.c_str(), &hints, &found);
  if (resolved != 0 || found == nullptr) {
    return InvalidArgumentError("listen is '" + address + "': cannot resolve host '" + host + "': " +
                                gai_strerror(resolved));
  }
  std::unique_ptr<ConnectionListener> listener(new ConnectionListener());
  std::string last_error = "no address";
  for (addrinfo* a = found; a != nullptr && listener->fd_ < 0; a = a->ai_next) {
    const int fd = socket(a->ai_family, a->ai_socktype | SOCK_NONBLOCK | SOCK_CLOEXEC, a->ai_protocol);
    if (fd < 0) {
      last_error = std::strerror(errno);
      continue;
    }
    const int one = 1, zero = 0;
    setsockopt(fd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof(one));
    if (a->ai_family == AF_INET6) setsockopt(fd, IPPROTO_IPV6, IPV6_V6ONLY, &zero, sizeof(zero));
    if (bind(fd, a->ai_addr, a->ai_addrlen) != 0 || listen(fd, SOMAXCONN) != 0) {
      last_error = std::strerror(errno);
      close(fd);
      continue;
    }
    listener->fd_ = fd;
  }
  freeaddrinfo(found);
  if (listener->fd_ < 0) {
    return UnavailableError("cannot listen for gRPC on '" + address + "': " + last_error);
  }
  sockaddr_storage bound{};
  socklen_t length = sizeof(bound);
  getsockname(listener->fd_, reinterpret_cast<sockaddr*>(&bound), &length);
  listener->address_ = FormatAddress(bound);
  listener->max_connections_ = max_connections;
  if (pipe2(listener->wake_, O_CLOEXEC | O_NONBLOCK) != 0) {
    return UnavailableError(std::string("cannot create the listener's wake-up pipe: ") + std::strerror(errno));
  }
  return listener;
}

size_t ConnectionListener::PruneEnded() {
  std::vector<pollfd> fds;
  fds.reserve(handed_over_.size());
  for (int fd : handed_over_) fds.push_back({fd, POLLRDHUP, 0});
  if (fds.empty() || poll(fds.data(), fds.size(), 0) <= 0) return handed_over_.size();
  handed_over_.clear();
  for (const pollfd& p : fds) {
    if ((p.revents & (POLLHUP | POLLRDHUP | POLLERR | POLLNVAL)) != 0) close(p.fd);
    else handed_over_.push_back(p.fd);
  }
  return handed_over_.size();
}

void ConnectionListener::Start(grpc::Server* server) {
  thread_ = std::thread([this, server] { Run(server); });
}

void ConnectionListener::Run(grpc::Server* server) {
  using Clock = std::chrono::steady_clock;
  int backoff_ms = 0;  // after an accept error: 10 ms doubling to 1 s
  auto last_warning = Clock::now() - std::chrono::hours(1);
  auto warn = [&](const std::string& message) {  // at most one line per second
    if (Clock::now() - last_warning < std::chrono::seconds(1)) return;
    last_warning = Clock::now();
    spdlog::warn("gRPC listener {}: {}", address_, message);
  };
  for (;;) {
    pollfd fds[2] = {{wake_[0], POLLIN, 0}, {fd_, static_cast<short>(backoff_ms > 0 ? 0 : POLLIN), 0}};
    const int ready = poll(fds, 2, backoff_ms > 0 ? backoff_ms : 1000);
    if (ready < 0 && errno != EINTR) {
      warn(std::string("poll failed: ") + std::strerror(errno));
      backoff_ms = 100;
      continue;
    }
    if (fds[0].revents != 0) return;  // Stop()
    if (backoff_ms > 0 && ready == 0) {
      fds[1].revents = POLLIN;  // the back-off is over: try again
    }
    PruneEnded();  // each wake-up (at least once a second): ended connections free their slot
    if ((fds[1].revents & POLLIN) == 0) continue;
    for (;;) {
      const int connection = accept4(fd_, nullptr, nullptr, SOCK_NONBLOCK | SOCK_CLOEXEC);
      if (connection < 0) {
        if (errno == EAGAIN || errno == EWOULDBLOCK) {
          backoff_ms = 0;
          break;
        }
        if (errno == EINTR || errno == ECONNABORTED || errno == EPROTO) continue;
        // EMFILE, ENFILE, ENOBUFS, ENOMEM: wait for descriptors or memory to come back.
        ++accept_errors_;
        backoff_ms = std::clamp(backoff_ms * 2, 10, 1000);
        warn(std::string("accept failed (") + std::strerror(errno) + "); retrying in " +
             std::to_string(backoff_ms) + " ms");
        break;
      }
      backoff_ms = 0;
      if (handed_over_.size() >= max_connections_ && PruneEnded() >= max_connections_) {
        ++refused_;
        close(connection);
        warn(std::to_string(max_connections_) + " connections open (max_connections); refusing new ones");
        continue;
      }
      const int duplicate = fcntl(connection, F_DUPFD_CLOEXEC, 0);
      if (duplicate < 0) {
        // No descriptor for it (EMFILE): like accept4's EMFILE, except that this connection
        // cannot go back to the queue; its client sees it close and retries.
        const std::string reason = std::strerror(errno);
        close(connection);
        ++accept_errors_;
        backoff_ms = std::clamp(backoff_ms * 2, 10, 1000);
        warn("cannot keep a connection (" + reason + "); retrying in " + std::to_string(backoff_ms) + " ms");
        break;
      }
      const int one = 1;
      setsockopt(connection, IPPROTO_TCP, TCP_NODELAY, &one, sizeof(one));
      handed_over_.push_back(duplicate);
      grpc::AddInsecureChannelFromFd(server, connection);  // gRPC owns `connection` from here
    }
  }
}

void ConnectionListener::Stop() {
  if (thread_.joinable()) {
    const char byte = 1;
    (void)!write(wake_[1], &byte, 1);
    thread_.join();
  }
  for (int* fd : {&fd_, &wake_[0], &wake_[1]}) {
    if (*fd >= 0) close(*fd);
    *fd = -1;
  }
}

size_t ConnectionListener::ShutdownConnections() {
  if (thread_.joinable()) return 0;  // the accept loop owns handed_over_ until Stop()
  PruneEnded();
  size_t ended = 0;
  for (int fd : handed_over_) {
    if (::shutdown(fd, SHUT_RDWR) == 0) ++ended;
    close(fd);
  }
  handed_over_.clear();
  return ended;
}

ConnectionListener::~ConnectionListener() {
  Stop();
  for (int fd : handed_over_) close(fd);  // the connections stay with gRPC
}

}  // namespace cpfloc::server
