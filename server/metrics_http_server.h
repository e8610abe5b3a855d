// A tiny HTTP/1.0 server on Boost.Asio for Prometheus scrapes: GET /metrics answers the text
// that `render` returns (when `authorize` lets the request's bearer token in), anything else 404.
// One connection at a time per request, closed after the response; requests larger than 8 KiB or
// slower than 5 s are dropped. The probes, for load balancers and Kubernetes that do not speak
// gRPC health: GET /healthz (liveness: the process serves) and GET /readyz (readiness: it should
// get traffic) answer 200 "ok", or 503 with the reason their check gives; both are always open.
// Accept errors (EMFILE at the descriptor limit) are retried after a back-off of 10 ms doubling
// to 1 s, never in a busy loop; at most kMaxConnections scrapes are served at once. Asio stays in
// the .cc.
#pragma once

#include <functional>
#include <memory>
#include <string>
#include <string_view>

#include "util/status.h"

namespace cpfloc::server {

class MetricsHttpServer {
 public:
  using Renderer = std::function<std::string()>;
  // "" when healthy, else why not (the body of the 503).
  using HealthCheck = std::function<std::string()>;
  // The HTTP status for a /metrics request with this Authorization header value ("" when
  // absent): 200 serves it, 401 / 403 refuse it.
  using Authorizer = std::function<int(std::string_view authorization)>;
  static constexpr size_t kMaxConnections = 32;

  // `address` is "host:port"; port 0 picks a free port (see address()). Without `live` /
  // `ready`, /healthz / /readyz are always 200; without `authorize` every scrape is served.
  static StatusOr<std::unique_ptr<MetricsHttpServer>> Start(const std::string& address, Renderer render,
                                                            HealthCheck live = nullptr,
                                                            HealthCheck ready = nullptr,
                                                            Authorizer authorize = nullptr);
  // Accept errors since start (each one waited out with a back-off).
  uint64_t accept_errors() const;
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
