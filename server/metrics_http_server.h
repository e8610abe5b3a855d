// A tiny HTTP/1.0 server on Boost.Asio for Prometheus scrapes: GET /metrics answers the text
// that `render` returns, anything else 404. One connection at a time per request, closed after
// the response; requests larger than 8 KiB or slower than 5 s are dropped. Asio stays in the .cc.
#pragma once

#include <functional>
#include <memory>
#include <string>

#include "util/status.h"

namespace cpfloc::server {

class MetricsHttpServer {
 public:
  using Renderer = std::function<std::string()>;

  // `address` is "host:port"; port 0 picks a free port (see address()).
  static StatusOr<std::unique_ptr<MetricsHttpServer>> Start(const std::string& address,
                                                            Renderer render);
  ~MetricsHttpServer();  // Stop()s

  // The bound "host:port".
  const std::string& address() const { return address_; }
  void Stop();

 private:
  struct Impl;
  MetricsHttpServer() = default;
  std::unique_ptr<Impl> impl_;
  std::string address_;
};

// Splits "host:port" / "[v6]:port"; InvalidArgument naming `field` when malformed.
Status SplitHostPort(const std::string& address, const std::string& field, std::string* host,
                     int* port);

}  // namespace cpfloc::server
