#include "client/load_report.h"

#include <cstdio>
#include <sstream>

namespace cpfloc::client {

namespace {

nlohmann::json LatencyToJson(const LatencySummary& s) {
  return {{"count", s.count}, {"min", s.min_ms}, {"mean", s.mean_ms}, {"p50", s.p50_ms},
          {"p90", s.p90_ms},  {"p99", s.p99_ms}, {"max", s.max_ms}};
}

std::string Fixed(double value, int digits) {
  char buffer[64];
  std::snprintf(buffer, sizeof(buffer), "%.*f", digits, value);
  return buffer;
}

}  // namespace

nlohmann::json LoadReportToJson(const LoadReport& r) {
  nlohmann::json j;
  j["mode"] = r.mode;
  j["rpc"] = r.rpc;
  j["concurrency"] = r.concurrency;
  if (r.mode == "open") j["target_rate"] = r.target_rate;
  j["duration_s"] = r.duration_seconds;
  j["elapsed_s"] = r.elapsed_seconds;
  j["models"] = r.models;
  j["requests"] = r.requests;
  j["ok"] = r.ok;
  j["localized"] = r.localized;
  j["errors"] = r.errors;
  j["errors_by_status"] = nlohmann::json::object();
  for (const auto& [name, count] : r.errors_by_status) j["errors_by_status"][name] = count;
  j["retries"] = r.retries;
  j["connection_failures"] = r.connection_failures;
  j["connection_backoff_seconds"] = r.connection_backoff_seconds;
  if (r.mode == "open") {
    j["late_starts"] = r.late_starts;
    j["unsent_slots"] = r.unsent_slots;
  }
  j["throughput_rps"] = r.throughput_rps;
  j["latency_ms"] = LatencyToJson(r.latency);
  j["per_model"] = nlohmann::json::object();
  for (const auto& [name, m] : r.per_model) {
    j["per_model"][name] = {{"requests", m.requests}, {"ok", m.ok},         {"localized", m.localized},
                            {"errors", m.errors},     {"latency_ms", LatencyToJson(m.latency)}};
  }
  return j;
}

std::string FormatLoadReport(const LoadReport& r) {
  std::ostringstream out;
  out << "load: " << (r.mode == "open" ? "open loop at " + Fixed(r.target_rate, 1) + " req/s" : std::string("closed loop"))
      << (r.rpc == "stream" ? " on LocalizeStream" : "") << ", " << r.concurrency << " concurrent, " << Fixed(r.elapsed_seconds, 1) << " s (asked "
      << Fixed(r.duration_seconds, 1) << " s), " << r.models.size() << (r.models.size() == 1 ? " model" : " models")
      << "\n";
  out << "  requests    " << r.requests << ": " << r.ok << " answered (" << r.localized << " localized), " << r.errors
      << " errors, " << r.retries << " retries";
  if (r.mode == "open") {
    out << ", " << r.late_starts << " late starts";
    if (r.unsent_slots > 0) out << ", " << r.unsent_slots << " slots unsent (every worker busy at the end)";
  }
  out << "\n";
  out << "  throughput  " << Fixed(r.throughput_rps, 2) << " req/s\n";
  out << "  latency ms  p50 " << Fixed(r.latency.p50_ms, 1) << "  p90 " << Fixed(r.latency.p90_ms, 1) << "  p99 "
      << Fixed(r.latency.p99_ms, 1) << "  max " << Fixed(r.latency.max_ms, 1) << "  (mean "
      << Fixed(r.latency.mean_ms, 1) << ", min " << Fixed(r.latency.min_ms, 1) << ")\n";
  if (r.connection_failures > 0) {
    out << "  connection failures " << r.connection_failures << " (server unreachable; the slots backed off "
        << Fixed(r.connection_backoff_seconds, 1) << " s in all)\n";
  }
  if (!r.errors_by_status.empty()) {
    out << "  errors     ";
    for (const auto& [name, count] : r.errors_by_status) out << " " << name << " " << count;
    out << "\n";
  }
  if (r.per_model.size() > 1) {
    for (const auto& [name, m] : r.per_model) {
      out << "  model " << name << ": " << m.requests << " requests, " << m.ok << " answered, " << m.errors
          << " errors, p50 " << Fixed(m.latency.p50_ms, 1) << " ms, p99 " << Fixed(m.latency.p99_ms, 1) << " ms\n";
    }
  }
  return out.str();
}

LoadRecorder::LoadRecorder(std::vector<std::string> models)
    : models_(std::move(models)), per_model_(models_.size()) {}

void LoadRecorder::RecordAnswer(size_t model_index, bool localized, double latency_ms, uint32_t attempts, bool late) {
  std::lock_guard lock(mutex_);
  PerModel& m = per_model_.at(model_index);
  ++m.counts.requests;
  ++m.counts.ok;
  if (localized) ++m.counts.localized;
  m.latencies_ms.push_back(latency_ms);
  latencies_ms_.push_back(latency_ms);
  retries_ += attempts > 0 ? attempts - 1 : 0;
  if (late) ++late_starts_;
}

void LoadRecorder::RecordError(size_t model_index, const std::string& status_name, uint32_t attempts, bool late) {
  std::lock_guard lock(mutex_);
  PerModel& m = per_model_.at(model_index);
  ++m.counts.requests;
  ++m.counts.errors;
  ++errors_by_status_[status_name];
  retries_ += attempts > 0 ? attempts - 1 : 0;
  if (late) ++late_starts_;
}

void LoadRecorder::RecordConnectionFailure(size_t model_index, bool late) {
  RecordError(model_index, "UNAVAILABLE", 1, late);
  std::lock_guard lock(mutex_);
  ++connection_failures_;
}

void LoadRecorder::RecordBackoff(double backoff_seconds) {
  std::lock_guard lock(mutex_);
  connection_backoff_seconds_ += backoff_seconds;
}

LoadRecorder::Live LoadRecorder::Snapshot() const {
  std::vector<double> latencies;
  Live live;
  {
    std::lock_guard lock(mutex_);
    for (const PerModel& m : per_model_) {
      live.requests += m.counts.requests;
      live.ok += m.counts.ok;
      live.errors += m.counts.errors;
    }
    latencies = latencies_ms_;
  }
  live.p50_ms = Summarize(std::move(latencies)).p50_ms;
  return live;
}

LoadReport LoadRecorder::Report() const {
  std::lock_guard lock(mutex_);
  LoadReport report;
  report.models = models_;
  for (size_t i = 0; i < models_.size(); ++i) {
    ModelLoad counts = per_model_[i].counts;
    counts.latency = Summarize(per_model_[i].latencies_ms);
    report.requests += counts.requests;
    report.ok += counts.ok;
    report.localized += counts.localized;
    report.errors += counts.errors;
    report.per_model[models_[i]] = counts;
  }
  report.errors_by_status = errors_by_status_;
  report.retries = retries_;
  report.late_starts = late_starts_;
  report.connection_failures = connection_failures_;
  report.connection_backoff_seconds = connection_backoff_seconds_;
  report.latency = Summarize(latencies_ms_);
  return report;
}

}  // namespace cpfloc::client
