// The benchmark's results format, as `cpfloc localize` writes it: `name qw qx qy qz tx ty tz`
// (cam_from_world) per localized query, `# FAILED name: reason` for the others, in list order,
// so that `cpfloc eval` scores a deployed server exactly like an offline run.
#pragma once

#include <string>
#include <vector>

#include "client/remote_result.h"
#include "util/status.h"

namespace cpfloc::client {

struct QueryOutcome {
  std::string name;
  Status error;         // the query could not be loaded or the call failed
  RemoteResult result;  // valid when error.ok()
};

// Written to PATH.tmp and renamed. FailedPrecondition naming the path when it cannot be written.
Status WriteResultsFile(const std::vector<QueryOutcome>& outcomes, const std::string& path);

// One JSON object per line: {"name", ...RemoteResultToJson} or {"name", "success": false, "error"},
// plus the keys `cpfloc eval --diagnostics` reads: "timings_ms": {"total": client round trip}
// and, when inliers were asked for, "inlier_query_indices".
Status WriteDiagnosticsFile(const std::vector<QueryOutcome>& outcomes, const std::string& path);

}  // namespace cpfloc::client
