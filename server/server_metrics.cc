#include "server/server_metrics.h"

#include <unistd.h>

#include <fstream>
#include <sstream>

#include "util/allocator.h"

namespace cpfloc::server {
namespace {

// Label values: backslash, double quote and newline are escaped (exposition format).
std::string Escape(const std::string& value) {
  std::string out;
  for (char c : value) {
    if (c == '\\') out += "\\\\";
    else if (c == '"') out += "\\\"";
    else if (c == '\n') out += "\\n";
    else out += c;
  }
  return out;
}

}  // namespace

uint64_t ResidentSetBytes() {
  std::ifstream statm("/proc/self/statm");
  uint64_t size_pages = 0, resident_pages = 0;
  if (!(statm >> size_pages >> resident_pages)) return 0;
  return resident_pages * static_cast<uint64_t>(sysconf(_SC_PAGESIZE));
}

void ServerMetrics::RecordRequest(const std::string& model, const std::string& status,
                                  double latency_seconds) {
  std::lock_guard lock(mutex_);
  ++requests_[{model, status}];
  Histogram& h = latency_[model];
  for (size_t i = 0; i < kLatencyBuckets.size(); ++i) {
    if (latency_seconds <= kLatencyBuckets[i]) {
      ++h.buckets[i];
      break;
    }
  }
  ++h.count;
  h.sum += latency_seconds;
}

void ServerMetrics::RecordLocalized(const std::string& model, bool success) {
  std::lock_guard lock(mutex_);
  ++localized_[{model, success}];
}

uint64_t ServerMetrics::RequestCount(const std::string& model, const std::string& status) const {
  std::lock_guard lock(mutex_);
  auto it = requests_.find({model, status});
  return it == requests_.end() ? 0 : it->second;
}

std::string ServerMetrics::Render(const ServerGauges& gauges) const {
  std::ostringstream out;
  {
    std::lock_guard lock(mutex_);
    out << "# HELP cpfloc_requests_total Localize requests by model and gRPC status.\n"
           "# TYPE cpfloc_requests_total counter\n";
    for (const auto& [key, count] : requests_) {
      out << "cpfloc_requests_total{model=\"" << Escape(key.first) << "\",status=\""
          << Escape(key.second) << "\"} " << count << "\n";
    }
    out << "# HELP cpfloc_localizations_total OK requests by whether a pose was found.\n"
           "# TYPE cpfloc_localizations_total counter\n";
    for (const auto& [key, count] : localized_) {
      out << "cpfloc_localizations_total{model=\"" << Escape(key.first) << "\",success=\""
          << (key.second ? "true" : "false") << "\"} " << count << "\n";
    }
    out << "# HELP cpfloc_request_latency_seconds Accepted to answered, per model.\n"
           "# TYPE cpfloc_request_latency_seconds histogram\n";
    for (const auto& [model, h] : latency_) {
      uint64_t cumulative = 0;
      for (size_t i = 0; i < kLatencyBuckets.size(); ++i) {
        cumulative += h.buckets[i];
        out << "cpfloc_request_latency_seconds_bucket{model=\"" << Escape(model) << "\",le=\""
            << kLatencyBuckets[i] << "\"} " << cumulative << "\n";
      }
      out << "cpfloc_request_latency_seconds_bucket{model=\"" << Escape(model)
          << "\",le=\"+Inf\"} " << h.count << "\n";
      out << "cpfloc_request_latency_seconds_sum{model=\"" << Escape(model) << "\"} " << h.sum
          << "\n";
      out << "cpfloc_request_latency_seconds_count{model=\"" << Escape(model) << "\"} " << h.count
          << "\n";
    }
  }
  out << "# HELP cpfloc_queue_depth Accepted requests waiting for a worker.\n"
         "# TYPE cpfloc_queue_depth gauge\n"
      << "cpfloc_queue_depth " << gauges.queue_depth << "\n"
      << "# HELP cpfloc_requests_running Requests a worker is computing.\n"
         "# TYPE cpfloc_requests_running gauge\n"
      << "cpfloc_requests_running " << gauges.running << "\n"
      << "# HELP cpfloc_workers Worker threads.\n# TYPE cpfloc_workers gauge\n"
      << "cpfloc_workers " << gauges.workers << "\n"
      << "# HELP cpfloc_connections_refused_total gRPC connections closed at once past max_connections.\n"
         "# TYPE cpfloc_connections_refused_total counter\n"
      << "cpfloc_connections_refused_total " << gauges.connections_refused << "\n"
      << "# HELP cpfloc_accept_errors_total Accept errors (e.g. EMFILE) waited out, per listener.\n"
         "# TYPE cpfloc_accept_errors_total counter\n"
      << "cpfloc_accept_errors_total{listener=\"grpc\"} " << gauges.grpc_accept_errors << "\n"
      << "cpfloc_accept_errors_total{listener=\"metrics\"} " << gauges.metrics_accept_errors << "\n"
      << "# HELP cpfloc_listener_stalled 1 once the gRPC listener stopped accepting (the process exits).\n"
         "# TYPE cpfloc_listener_stalled gauge\n"
      << "cpfloc_listener_stalled " << (gauges.listener_stalled ? 1 : 0) << "\n";
  out << "# HELP cpfloc_model_info Hosted models (1 per model, labelled with version and state).\n"
         "# TYPE cpfloc_model_info gauge\n";
  for (const auto& m : gauges.models) {
    out << "cpfloc_model_info{model=\"" << Escape(m.spec.name) << "\",version=\""
        << Escape(m.spec.version) << "\",state=\"" << ModelStateName(m.state) << "\"} 1\n";
  }
  out << "# HELP cpfloc_model_mapped_bytes Memory-mapped model file size.\n"
         "# TYPE cpfloc_model_mapped_bytes gauge\n";
  for (const auto& m : gauges.models) {
    out << "cpfloc_model_mapped_bytes{model=\"" << Escape(m.spec.name) << "\",version=\""
        << Escape(m.spec.version) << "\"} " << m.file_bytes << "\n";
  }
  out << "# HELP cpfloc_model_derived_bytes Heap memory a model derived at open (image -> point index).\n"
         "# TYPE cpfloc_model_derived_bytes gauge\n";
  for (const auto& m : gauges.models) {
    out << "cpfloc_model_derived_bytes{model=\"" << Escape(m.spec.name) << "\",version=\""
        << Escape(m.spec.version) << "\"} " << m.derived_bytes << "\n";
  }
  out << "# HELP cpfloc_model_requests_in_flight Requests holding the serving version.\n"
         "# TYPE cpfloc_model_requests_in_flight gauge\n";
  for (const auto& m : gauges.models) {
    out << "cpfloc_model_requests_in_flight{model=\"" << Escape(m.spec.name) << "\"} "
        << m.requests_in_flight << "\n";
  }
  out << "# HELP cpfloc_process_resident_bytes Resident set size of the server.\n"
         "# TYPE cpfloc_process_resident_bytes gauge\n"
      << "cpfloc_process_resident_bytes " << ResidentSetBytes() << "\n";
  // In use vs. retained tells a leak (in use grows) from allocator retention (retained grows).
  if (const HeapUsage heap = CurrentHeapUsage(); heap.available) {
    out << "# HELP cpfloc_heap_bytes C library heap (mallinfo2): in use by the server, or freed and retained.\n"
           "# TYPE cpfloc_heap_bytes gauge\n"
        << "cpfloc_heap_bytes{state=\"in_use\"} " << heap.in_use_bytes << "\n"
        << "cpfloc_heap_bytes{state=\"retained\"} " << heap.retained_bytes << "\n";
    out << "# HELP cpfloc_heap_trims_total Returns of the heap's freed memory to the kernel (heap_trim_interval_seconds).\n"
           "# TYPE cpfloc_heap_trims_total counter\n"
        << "cpfloc_heap_trims_total " << gauges.heap_trims << "\n"
        << "# HELP cpfloc_heap_trim_released_bytes_total Resident bytes those trims returned.\n"
           "# TYPE cpfloc_heap_trim_released_bytes_total counter\n"
        << "cpfloc_heap_trim_released_bytes_total " << gauges.heap_trim_released_bytes << "\n";
  }
  return out.str();
}

}  // namespace cpfloc::server
