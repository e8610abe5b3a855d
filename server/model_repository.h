// A model repository on disk: <root>/<name>/<version>/model.cpfm. Each name is served at its
// latest version under VersionLess: version folders made of digits compare as numbers of any
// length (2 < 10 < 100000000000000000000), and come before named versions (e.g. dates
// 2024-05-01), which compare as text. Two folders spelling the same number ("1" and "01") are
// ambiguous: both are skipped with a warning, and the latest other version is served.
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

// Whether version label `a` is older than `b`: a strict total order. Numbers (digit strings of
// any length) by value, then names as text; numbers before names; equal numbers spelled
// differently by text ("01" < "1", the tie rule; ScanModelRepository refuses such pairs).
bool VersionLess(const std::string& a, const std::string& b);
// Whether `a` and `b` are different spellings of one number ("1", "01").
bool VersionsAmbiguous(const std::string& a, const std::string& b);

}  // namespace cpfloc::server
