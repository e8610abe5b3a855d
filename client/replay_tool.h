// `cpfloc-client replay`: a whole hloc query list through the server, results in the benchmark
// format (so `cpfloc eval` scores a deployed server like an offline `cpfloc localize` run).
#pragma once

#include <cstdint>
#include <string>

#include "client/connection_options.h"
#include "client/remote_result.h"
#include "features/sift_extractor.h"

namespace cpfloc::client {

struct ReplayToolOptions {
  ConnectionOptions connection;
  RequestSettings request;
  std::string queries_path;      // hloc list: name [MODEL w h params...]
  std::string features_path;     // COLMAP database, or
  std::string images_dir;        // a folder of the query images (SIFT extracted here)
  std::string out_path;          // results: name qw qx qy qz tx ty tz
  std::string diagnostics_path;  // optional JSON lines, one per query
  uint32_t concurrency = 1;      // requests in flight
  bool ignore_intrinsics = false;  // send no intrinsics even when the list has them
  std::string priors_path;       // optional: name x y z radius_m [qw qx qy qz max_deg]
  // Issue 15: send the list in order over one LocalizeStream (the server's stream prior: each
  // localized frame's pose is the next frame's prior); needs concurrency 1.
  bool stream = false;
  std::string timestamps_path;   // optional with --stream: name seconds (the frames' capture times)
  SiftExtractionOptions sift;
};

// Exit codes: 0 every query answered (localized or not); 2 some requests failed (the results
// file still lists them as FAILED); 1 nothing was sent (bad input, unknown model, no server).
int RunReplayTool(const ReplayToolOptions& options);

}  // namespace cpfloc::client
