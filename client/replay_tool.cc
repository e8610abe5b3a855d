#include "client/replay_tool.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>
#include <unordered_map>
#include <atomic>
#include <cstdio>
#include <thread>

#include "client/localization_client.h"
#include "client/results_file.h"
#include "colmap/query_list.h"
#include "features/query_source.h"
#include "pipeline/prior_file.h"
#include "util/progress.h"

namespace cpfloc::client {

namespace {

int Fail(const Status& status) {
  std::fprintf(stderr, "cpfloc-client replay: %s\n", status.ToString().c_str());
  return 1;
}

// `name seconds` per line ('#' comments).
StatusOr<std::unordered_map<std::string, double>> ReadTimestamps(const std::string& path) {
  std::ifstream in(path);
  if (!in) return NotFoundError("cannot open timestamps file '" + path + "'");
  std::unordered_map<std::string, double> times;
  std::string line;
  for (size_t number = 1; std::getline(in, line); ++number) {
    std::istringstream fields(line);
    std::string name;
    double seconds = 0;
    if (!(fields >> name) || name[0] == '#') continue;
    if (!(fields >> seconds) || !std::isfinite(seconds) || seconds < 0) {
      return InvalidArgumentError(path + ":" + std::to_string(number) +
                                  ": expected 'name seconds' with seconds finite and >= 0");
    }
    times[name] = seconds;
  }
  return times;
}

}  // namespace

int RunReplayTool(const ReplayToolOptions& o) {
  if (o.features_path.empty() == o.images_dir.empty()) {
    return Fail(InvalidArgumentError("give exactly one of --features DB and --images DIR"));
  }
  if (o.concurrency < 1 || o.concurrency > 256) {
    return Fail(InvalidArgumentError("--concurrency is " + std::to_string(o.concurrency) + "; must be in [1, 256]"));
  }
  if (o.out_path.empty()) return Fail(InvalidArgumentError("--out is empty"));
  if (o.stream && o.concurrency != 1) {
    return Fail(InvalidArgumentError("--stream sends the frames in order on one stream; --concurrency must be 1"));
  }
  if (!o.timestamps_path.empty() && !o.stream) {
    return Fail(InvalidArgumentError("--timestamps needs --stream"));
  }
  std::unordered_map<std::string, LocationPrior> priors;
  if (!o.priors_path.empty()) {
    auto read = ReadPriorFile(o.priors_path);
    if (!read.ok()) return Fail(read.status());
    priors = std::move(read).value();
  }
  std::unordered_map<std::string, double> timestamps;
  if (!o.timestamps_path.empty()) {
    auto read = ReadTimestamps(o.timestamps_path);
    if (!read.ok()) return Fail(read.status());
    timestamps = std::move(read).value();
  }
  auto queries = colmap::ReadQueryList(o.queries_path);
  if (!queries.ok()) return Fail(queries.status());
  if (o.ignore_intrinsics) {
    for (auto& entry : *queries) entry.camera.reset();
  }
  auto source = QuerySource::Open(o.features_path.empty() ? o.images_dir : o.features_path, o.sift);
  if (!source.ok()) return Fail(source.status());
  auto client = LocalizationClient::Create(o.connection);
  if (!client.ok()) return Fail(client.status());
  // Before any work: is the server there and does it host the model?
  auto model = (*client)->GetModelStatus(o.request.model);
  if (!model.ok()) return Fail(model.status());

  std::unique_ptr<LocalizationStream> stream;
  if (o.stream) {
    // The whole sequence's deadline: every frame's, plus a minute.
    const double seconds = o.connection.deadline_seconds * static_cast<double>(queries->size()) + 60.0;
    auto opened = (*client)->OpenStream(o.request.model, seconds);
    if (!opened.ok()) return Fail(opened.status());
    stream = std::move(opened).value();
  }

  std::vector<QueryOutcome> outcomes(queries->size());
  std::atomic<size_t> next{0};
  std::atomic<bool> server_gone{false};
  Progress progress("replaying on " + o.connection.target, queries->size());
  auto worker = [&] {
    for (size_t i = next++; i < queries->size(); i = next++) {
      QueryOutcome& outcome = outcomes[i];
      outcome.name = (*queries)[i].name;
      if (server_gone) {
        outcome.error = UnavailableError("not sent: the server was unavailable for an earlier query");
      } else if (auto query = (*source)->Load((*queries)[i]); !query.ok()) {
        outcome.error = query.status();
      } else if (auto result = [&]() -> StatusOr<RemoteResult> {
                   if (const auto prior = priors.find(outcome.name); prior != priors.end()) {
                     query->prior = prior->second;
                   }
                   if (stream == nullptr) return (*client)->Localize(query->view(), o.request, outcome.name);
                   RequestSettings settings = o.request;
                   if (const auto t = timestamps.find(outcome.name); t != timestamps.end()) {
                     settings.timestamp_s = t->second;
                   }
                   CPFLOC_ASSIGN_OR_RETURN(const PreparedRequest prepared,
                                           LocalizationClient::Prepare(query->view(), settings));
                   return stream->Localize(prepared, outcome.name);
                 }();
                 !result.ok()) {
        outcome.error = result.status();
        // Retries already waited for it; the remaining queries would only wait again.
        if (result.status().code() == StatusCode::kUnavailable) server_gone = true;
      } else {
        outcome.result = std::move(result).value();
      }
      progress.Advance();
    }
  };
  std::vector<std::thread> workers;
  for (uint32_t t = 1; t < o.concurrency; ++t) workers.emplace_back(worker);
  worker();
  for (auto& w : workers) w.join();
  progress.Finish();
  if (stream != nullptr) {
    if (Status closed = stream->Close(); !closed.ok() && !server_gone) {
      std::fprintf(stderr, "cpfloc-client replay: the stream ended with %s\n", closed.ToString().c_str());
    }
  }

  if (Status written = WriteResultsFile(outcomes, o.out_path); !written.ok()) return Fail(written);
  if (!o.diagnostics_path.empty()) {
    if (Status written = WriteDiagnosticsFile(outcomes, o.diagnostics_path); !written.ok()) return Fail(written);
  }

  size_t localized = 0, failed_requests = 0;
  std::vector<double> latencies;
  for (const auto& outcome : outcomes) {
    if (!outcome.error.ok()) {
      ++failed_requests;
      continue;
    }
    if (outcome.result.success) ++localized;
    latencies.push_back(outcome.result.latency_ms);
  }
  std::sort(latencies.begin(), latencies.end());
  const double median = latencies.empty() ? 0.0 : latencies[latencies.size() / 2];
  std::printf("localized %zu / %zu queries on %s, model %s version %s (median %.1f ms per request) -> %s\n",
              localized, outcomes.size(), o.connection.target.c_str(), o.request.model.c_str(),
              model->version.c_str(), median, o.out_path.c_str());
  for (const auto& outcome : outcomes) {
    if (!outcome.error.ok()) {
      std::printf("  %s: error: %s\n", outcome.name.c_str(), outcome.error.ToString().c_str());
    } else if (!outcome.result.success) {
      std::printf("  %s: not localized: %s\n", outcome.name.c_str(), outcome.result.failure_reason.c_str());
    }
  }
  if (failed_requests > 0) {
    std::fprintf(stderr, "cpfloc-client replay: %zu of %zu requests failed (listed above)\n", failed_requests,
                 outcomes.size());
    return 2;
  }
  return 0;
}

}  // namespace cpfloc::client
