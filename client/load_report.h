// What a load run measured: the recorder the request threads write into, and the final report
// (text and JSON).
#pragma once

#include <cstdint>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "client/latency_stats.h"

namespace cpfloc::client {

struct ModelLoad {
  uint64_t requests = 0;
  uint64_t ok = 0;          // answered (localized or not)
  uint64_t localized = 0;
  uint64_t errors = 0;      // failed calls, after retries
  LatencySummary latency;   // of the answered requests
};

struct LoadReport {
  std::string mode;             // "closed" (each slot sends when its last answer came) or "open"
  std::string rpc = "unary";    // "unary" (Localize) or "stream" (one LocalizeStream per slot)
  uint32_t concurrency = 0;
  double target_rate = 0.0;     // requests/s in open-loop mode
  double duration_seconds = 0.0;  // asked
  double elapsed_seconds = 0.0;   // first send to last answer
  std::vector<std::string> models;
  uint64_t requests = 0;
  uint64_t ok = 0;
  uint64_t localized = 0;
  uint64_t errors = 0;
  uint64_t retries = 0;         // extra attempts spent on UNAVAILABLE / RESOURCE_EXHAUSTED
  // Calls that could not reach the server (UNAVAILABLE after the retries; also in `errors`).
  // After each, its slot backs off (retry policy) before sending again.
  uint64_t connection_failures = 0;
  double connection_backoff_seconds = 0.0;  // all slots' back-off waits, added up
  uint64_t late_starts = 0;     // open loop: sent > 10 ms after their slot (all workers busy)
  // Open loop: slots of the duration never sent because it ended with every worker still busy
  // (the server answered slower than --rate allows at this --concurrency): the backlog.
  uint64_t unsent_slots = 0;
  std::map<std::string, uint64_t> errors_by_status;  // gRPC code name -> count
  double throughput_rps = 0.0;  // answered requests per elapsed second
  LatencySummary latency;       // answered requests; open loop: from the slot's scheduled time
  std::map<std::string, ModelLoad> per_model;
};

nlohmann::json LoadReportToJson(const LoadReport& report);
std::string FormatLoadReport(const LoadReport& report);

// Thread-safe tally of a run.
class LoadRecorder {
 public:
  explicit LoadRecorder(std::vector<std::string> models);

  void RecordAnswer(size_t model_index, bool localized, double latency_ms, uint32_t attempts, bool late);
  void RecordError(size_t model_index, const std::string& status_name, uint32_t attempts, bool late);
  // An UNAVAILABLE error (counted as one), then the slot's back-off of `backoff_seconds`.
  void RecordConnectionFailure(size_t model_index, bool late);
  void RecordBackoff(double backoff_seconds);

  struct Live {
    uint64_t requests = 0, ok = 0, errors = 0;
    double p50_ms = 0.0;
  };
  Live Snapshot() const;

  // The report; mode, concurrency, rate and durations are filled in by the caller.
  LoadReport Report() const;

 private:
  struct PerModel {
    ModelLoad counts;
    std::vector<double> latencies_ms;
  };
  mutable std::mutex mutex_;
  std::vector<std::string> models_;
  std::vector<PerModel> per_model_;
  std::vector<double> latencies_ms_;
  std::map<std::string, uint64_t> errors_by_status_;
  uint64_t retries_ = 0;
  uint64_t late_starts_ = 0;
  uint64_t connection_failures_ = 0;
  double connection_backoff_seconds_ = 0.0;
};

}  // namespace cpfloc::client
