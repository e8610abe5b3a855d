// Prometheus metrics of the server, rendered in the text exposition format (version 0.0.4):
// requests by model and status code, a latency histogram per model, queue depth and models
// with their mapped memory (the gauges are read at render time from a snapshot).
#pragma once

#include <array>
#include <cstdint>
#include <map>
#include <mutex>
#include <string>
#include <utility>
#include <vector>

#include "server/model_manager.h"

namespace cpfloc::server {

struct ServerGauges {
  size_t queue_depth = 0;
  size_t running = 0;
  size_t workers = 0;
  // Listeners (issue 13): connections closed at once past max_connections, and accept errors
  // (EMFILE ...) that the gRPC and metrics accept loops waited out.
  uint64_t connections_refused = 0;
  uint64_t grpc_accept_errors = 0;
  uint64_t metrics_accept_errors = 0;
  bool listener_stalled = false;
  // The heap trimmer (server/heap_trimmer.h): trims run and the resident bytes they returned.
  uint64_t heap_trims = 0;
  uint64_t heap_trim_released_bytes = 0;
  std::vector<ModelStatusInfo> models;
};

class ServerMetrics {
 public:
  // Upper bounds of the latency histogram, seconds.
  static constexpr std::array<double, 12> kLatencyBuckets = {
      0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1.0, 2.5, 10.0};

  // `status` is the gRPC code name ("OK", "INVALID_ARGUMENT", ...); `model` as requested.
  void RecordRequest(const std::string& model, const std::string& status, double latency_seconds);
  // For the localization outcome of OK requests.
  void RecordLocalized(const std::string& model, bool success);

  std::string Render(const ServerGauges& gauges) const;

  // Requests recorded for (model, status); tests and logs.
  uint64_t RequestCount(const std::string& model, const std::string& status) const;

 private:
  struct Histogram {
    std::array<uint64_t, kLatencyBuckets.size()> buckets{};  // cumulative at render time
    uint64_t count = 0;
    double sum = 0;
  };
  mutable std::mutex mutex_;
  std::map<std::pair<std::string, std::string>, uint64_t> requests_;
  std::map<std::pair<std::string, bool>, uint64_t> localized_;
  std::map<std::string, Histogram> latency_;
};

// Resident set size of this process in bytes (from /proc/self/statm), 0 if unavailable.
uint64_t ResidentSetBytes();

}  // namespace cpfloc::server
