// Results files of `cpfloc localize` (and of the visual-localization benchmark): one line per
// localized query, `name qw qx qy qz tx ty tz` (cam_from_world), and `# FAILED name: reason`
// for a query that was tried but not localized. Other '#' lines and blank lines are skipped.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <string>
#include <vector>

#include "util/status.h"

namespace cpfloc::eval {

struct ResultEntry {
  std::string name;
  bool localized = false;  // false: a `# FAILED` line
  std::string failure_reason;
  Eigen::Quaterniond cam_from_world_rotation = Eigen::Quaterniond::Identity();
  Eigen::Vector3d cam_from_world_translation = Eigen::Vector3d::Zero();
  size_t line = 0;  // 1-based line in the file (0: not from a file)
};

// Errors name the file and the line: wrong number of fields, a non-number or non-finite value,
// a quaternion that is not unit length (1e-3), a name given twice. A file without any pose or
// FAILED line (empty, or only comments) is an error naming the file.
StatusOr<std::vector<ResultEntry>> ReadResultsFile(const std::string& path);

// Parses file contents; `path` only names the source in error messages.
StatusOr<std::vector<ResultEntry>> ParseResults(const std::string& contents,
                                                const std::string& path);

}  // namespace cpfloc::eval
