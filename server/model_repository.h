// A model repository on disk: <root>/<name>/<version>/model.cpfm. Each name is served at its
// latest version: the largest number when the version folders are numbers (1, 2, 10), else the
// last in lexicographic order (e.g. dates 2024-05-01).
#pragma once

#include <string>
#include <vector>

#include "server/model_spec.h"
#include "util/status.h"

namespace cpfloc::server {

inline constexpr const char* kRepositoryModelFileName = "model.cpfm";

// One spec per model folder that has at least one version with a model file, sorted by name.
// Folders whose name is not a valid model name or version label, and versions without
// model.cpfm, are skipped (with a warning). NotFound when `root` is not a directory.
StatusOr<std::vector<ModelSpec>> ScanModelRepository(const std::string& root);

// Whether version label `a` is older than `b` (numeric when both are numbers).
bool VersionLess(const std::string& a, const std::string& b);

}  // namespace cpfloc::server
