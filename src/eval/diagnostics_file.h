// The per-query diagnostics JSON lines of `cpfloc localize --diagnostics`: what eval needs of
// them (inlier counts, inlier keypoint indices for the match overlay, latency).
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "util/status.h"

namespace cpfloc::eval {

struct QueryDiagnostics {
  std::string name;
  bool success = false;
  size_t num_inliers = 0;
  std::vector<uint32_t> inlier_query_indices;  // empty when the file was written without them
  double focal_length = 0;
  double total_ms = -1;  // -1: not recorded
  size_t line = 0;
};

// name -> diagnostics. Errors name the file and the line: not JSON, no "name", a field of the
// wrong type, a name given twice.
StatusOr<std::map<std::string, QueryDiagnostics>> ReadDiagnosticsFile(const std::string& path);

}  // namespace cpfloc::eval
