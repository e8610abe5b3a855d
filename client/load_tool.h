// `cpfloc-client load`: closed-loop (--max) or open-loop (--rate R) load for a fixed duration,
// requests spread round-robin over one or more models and over the query list; a live progress
// line and a final report (throughput, latency percentiles, errors by gRPC status).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "client/connection_options.h"
#include "client/load_report.h"
#include "client/remote_result.h"
#include "features/sift_extractor.h"

namespace cpfloc::client {

struct LoadToolOptions {
  ConnectionOptions connection;
  RequestSettings request;          // model is taken from `models`
  std::vector<std::string> models;  // requests alternate between them
  std::string queries_path;
  std::string features_path;        // COLMAP database or folder of images (read once, up front)
  uint32_t concurrency = 2;         // requests in flight at most
  double rate = 0.0;                // open loop: requests/s; 0 = closed loop (--max)
  double duration_seconds = 10.0;
  bool stream = false;              // each slot sends on one LocalizeStream (as a vehicle does)
  bool json = false;                // print the report as JSON
  std::string report_path;          // also write the JSON report here
  SiftExtractionOptions sift;
};

// Exit codes: 0 the run completed without failed requests; 2 completed with failed requests
// (see the report); 1 it could not start (bad input, unknown model, no server).
int RunLoadTool(const LoadToolOptions& options);

}  // namespace cpfloc::client
