// hloc-style query lists: one line per query, `name MODEL width height params...`
// (e.g. `0002.jpg SIMPLE_RADIAL 1600 1067 1434.85 792.03 524.55 -0.0024`). A line holding only a
// name is allowed (intrinsics unknown).
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "colmap/reconstruction.h"
#include "util/status.h"

namespace cpfloc::colmap {

struct QueryEntry {
  std::string name;
  std::optional<Camera> camera;  // camera_id is 0
};

// Errors name the file and line number; an unknown MODEL is reported as such (with the accepted
// models) before WIDTH / HEIGHT are read.
StatusOr<std::vector<QueryEntry>> ReadQueryList(const std::string& path);
Status WriteQueryList(const std::vector<QueryEntry>& queries, const std::string& path);

}  // namespace cpfloc::colmap
