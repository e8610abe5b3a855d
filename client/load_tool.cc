#include "client/load_tool.h"

#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <mutex>
#include <random>
#include <set>
#include <thread>

#include "client/localization_client.h"
#include "client/retry_policy.h"
#include "colmap/query_list.h"
#include "features/query_source.h"
#include "util/progress.h"

namespace cpfloc::client {

namespace {

using Clock = std::chrono::steady_clock;

int Fail(const Status& status) {
  std::fprintf(stderr, "cpfloc-client load: %s\n", status.ToString().c_str());
  return 1;
}

double SecondsBetween(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double>(b - a).count();
}

Clock::duration Seconds(double s) {
  return std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(s));
}

Status CheckOptions(const LoadToolOptions& o) {
  if (o.models.empty()) return InvalidArgumentError("give at least one --model");
  if (std::set<std::string>(o.models.begin(), o.models.end()).size() != o.models.size()) {
    return InvalidArgumentError("--model names a model twice");
  }
  if (o.concurrency < 1 || o.concurrency > 1024) {
    return InvalidArgumentError("--concurrency is " + std::to_string(o.concurrency) + "; must be in [1, 1024]");
  }
  if (!std::isfinite(o.rate) || o.rate < 0.0 || o.rate > 1e6) {
    return InvalidArgumentError("--rate is " + std::to_string(o.rate) + " requests/s; must be in (0, 1e6]");
  }
  if (!std::isfinite(o.duration_seconds) || o.duration_seconds <= 0.0 || o.duration_seconds > 7 * 86400.0) {
    return InvalidArgumentError("--duration is " + std::to_string(o.duration_seconds) +
                                " s; must be in (0, 604800]");
  }
  if (o.features_path.empty()) return InvalidArgumentError("--features is empty; give a database or image folder");
  return Status::Ok();
}

// One line redrawn in place on a terminal; a log line every few seconds otherwise.
class LiveLine {
 public:
  LiveLine() : tty_(isatty(STDERR_FILENO) != 0) {}
  void Show(double elapsed, double duration, const LoadRecorder::Live& live, bool final_line) {
    const double rate = elapsed > 0 ? static_cast<double>(live.ok) / elapsed : 0.0;
    char line[256];
    std::snprintf(line, sizeof(line),
                  "load %5.1f / %.1f s  %llu sent  %llu answered  %llu errors  %.1f req/s  p50 %.1f ms", elapsed,
                  duration, static_cast<unsigned long long>(live.requests), static_cast<unsigned long long>(live.ok),
                  static_cast<unsigned long long>(live.errors), rate, live.p50_ms);
    if (tty_) {
      std::fprintf(stderr, "\r%s\033[K%s", line, final_line ? "\n" : "");
    } else if (final_line || elapsed - last_logged_ >= 5.0) {
      std::fprintf(stderr, "%s\n", line);
      last_logged_ = elapsed;
    }
    std::fflush(stderr);
  }
  bool tty() const { return tty_; }

 private:
  bool tty_;
  double last_logged_ = 0.0;
};

}  // namespace

int RunLoadTool(const LoadToolOptions& o) {
  if (Status ok = CheckOptions(o); !ok.ok()) return Fail(ok);
  auto queries = colmap::ReadQueryList(o.queries_path);
  if (!queries.ok()) return Fail(queries.status());
  if (queries->empty()) return Fail(InvalidArgumentError("query list '" + o.queries_path + "' is empty"));
  auto source = QuerySource::Open(o.features_path, o.sift);
  if (!source.ok()) return Fail(source.status());
  auto client = LocalizationClient::Create(o.connection);
  if (!client.ok()) return Fail(client.status());
  for (const std::string& model : o.models) {
    if (auto status = (*client)->GetModelStatus(model); !status.ok()) return Fail(status.status());
  }

  // Every request is built before the clock starts: the run measures the server, not SIFT.
  std::vector<std::vector<PreparedRequest>> requests(o.models.size());  // [model][query]
  {
    Progress progress("loading queries", queries->size());
    for (const auto& entry : *queries) {
      auto query = (*source)->Load(entry);
      if (!query.ok()) return Fail(query.status());
      for (size_t m = 0; m < o.models.size(); ++m) {
        RequestSettings settings = o.request;
        settings.model = o.models[m];
        auto prepared = LocalizationClient::Prepare(query->view(), settings);
        if (!prepared.ok()) return Fail(prepared.status().WithContext("query '" + entry.name + "'"));
        requests[m].push_back(std::move(prepared).value());
      }
      progress.Advance();
    }
  }

  LoadRecorder recorder(o.models);
  std::mutex first_errors_mutex;
  std::set<int> first_errors;  // gRPC codes whose first message was printed
  const bool open_loop = o.rate > 0.0;
  std::atomic<uint64_t> next{0};
  std::atomic<bool> stop{false};
  const auto start = Clock::now();
  const auto end = start + Seconds(o.duration_seconds);
  const size_t num_models = o.models.size();
  const size_t num_queries = queries->size();

  auto worker = [&] {
    // --stream: this slot's LocalizeStream per model (a stream is routed by its model), opened on
    // first use and again after an error ended it.
    std::vector<std::unique_ptr<LocalizationStream>> streams(num_models);
    // Unreachable server: this slot waits (the retry policy's back-off, growing with the failures
    // in a row) before its next request, instead of failing as fast as the channel refuses.
    uint32_t failures_in_a_row = 0;
    std::mt19937_64 jitter{std::random_device{}()};
    auto back_off = [&] {
      const double wanted = BackoffSeconds(o.connection, failures_in_a_row,
                                           std::uniform_real_distribution<double>(0.0, 1.0)(jitter));
      const auto until = std::min(end, Clock::now() + Seconds(wanted));
      const auto started = Clock::now();
      while (!stop && Clock::now() < until) {
        std::this_thread::sleep_until(std::min(until, Clock::now() + std::chrono::milliseconds(20)));
      }
      recorder.RecordBackoff(SecondsBetween(started, Clock::now()));
    };
    auto localize = [&](size_t model, const PreparedRequest& request, const std::string& id) -> StatusOr<RemoteResult> {
      if (!o.stream) return (*client)->Localize(request, id, &stop);
      std::unique_ptr<LocalizationStream>& stream = streams[model];
      if (stream == nullptr) {
        CPFLOC_ASSIGN_OR_RETURN(stream, (*client)->OpenStream(o.models[model],
                                                              o.duration_seconds + o.connection.deadline_seconds));
      }
      auto result = stream->Localize(request, id);
      if (!result.ok()) stream.reset();
      return result;
    };
    for (;;) {
      const uint64_t k = next++;
      // Open loop: request k belongs to the slot start + k / rate, whatever the answers do.
      const auto scheduled = open_loop ? start + Seconds(static_cast<double>(k) / o.rate) : Clock::now();
      if (scheduled >= end || Clock::now() >= end) break;
      if (open_loop) std::this_thread::sleep_until(scheduled);
      const auto sent = Clock::now();
      const bool late = open_loop && sent - scheduled > std::chrono::milliseconds(10);
      const size_t model = k % num_models;
      const size_t query = (k / num_models) % num_queries;
      auto result = localize(model, requests[model][query], "load-" + std::to_string(k));
      // Open loop measures from the slot, so a slow server cannot hide its backlog (no
      // coordinated omission); closed loop from the send.
      const double latency_ms = std::chrono::duration<double, std::milli>(Clock::now() - scheduled).count();
      if (result.ok()) {
        failures_in_a_row = 0;
        recorder.RecordAnswer(model, result->success, latency_ms, result->attempts, late);
      } else if (result.status().code() == StatusCode::kUnavailable) {
        ++failures_in_a_row;
        recorder.RecordConnectionFailure(model, late);
        back_off();
      } else {
        failures_in_a_row = 0;
        const int code = static_cast<int>(result.status().code());
        recorder.RecordError(model, GrpcCodeName(code), 1, late);
        // The report counts errors by status; the first message of each status says why.
        std::lock_guard lock(first_errors_mutex);
        if (first_errors.insert(code).second) {
          std::fprintf(stderr, "cpfloc-client load: first %s: %s\n", GrpcCodeName(code).c_str(),
                       result.status().message().c_str());
        }
      }
    }
    for (auto& stream : streams) {
      if (stream != nullptr) (void)stream->Close();
    }
  };

  std::vector<std::thread> workers;
  for (uint32_t t = 0; t < o.concurrency; ++t) workers.emplace_back(worker);
  LiveLine live;
  // The live line until the duration ends; then the stragglers finish (bounded by --deadline).
  const auto step = std::chrono::milliseconds(live.tty() ? 250 : 1000);
  for (auto now = Clock::now(); now < end; now = Clock::now()) {
    std::this_thread::sleep_for(std::min<Clock::duration>(step, end - now));
    live.Show(std::min(SecondsBetween(start, Clock::now()), o.duration_seconds), o.duration_seconds,
              recorder.Snapshot(), false);
  }
  stop = true;
  for (auto& w : workers) w.join();
  const double elapsed = SecondsBetween(start, Clock::now());
  live.Show(elapsed, o.duration_seconds, recorder.Snapshot(), true);

  LoadReport report = recorder.Report();
  report.mode = open_loop ? "open" : "closed";
  report.rpc = o.stream ? "stream" : "unary";
  report.concurrency = o.concurrency;
  report.target_rate = o.rate;
  if (open_loop) {
    // The slots scheduled within the duration (the workers' own test), less those sent.
    auto scheduled_in_time = [&](uint64_t k) { return start + Seconds(static_cast<double>(k) / o.rate) < end; };
    auto slots = static_cast<uint64_t>(std::ceil(o.rate * o.duration_seconds));
    while (slots > 0 && !scheduled_in_time(slots - 1)) --slots;
    while (scheduled_in_time(slots)) ++slots;
    report.unsent_slots = slots > report.requests ? slots - report.requests : 0;
  }
  report.duration_seconds = o.duration_seconds;
  report.elapsed_seconds = elapsed;
  report.throughput_rps = elapsed > 0 ? static_cast<double>(report.ok) / elapsed : 0.0;
  const nlohmann::json json = LoadReportToJson(report);
  if (o.json) {
    std::printf("%s\n", json.dump(2).c_str());
  } else {
    std::printf("%s", FormatLoadReport(report).c_str());
  }
  if (!o.report_path.empty()) {
    std::ofstream out(o.report_path);
    out << json.dump(2) << "\n";
    if (!out.flush()) return Fail(FailedPreconditionError("cannot write --report '" + o.report_path + "'"));
  }
  return report.errors > 0 ? 2 : 0;
}

}  // namespace cpfloc::client
