#include "server/model_repository.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <filesystem>
#include <system_error>

namespace cpfloc::server {
namespace fs = std::filesystem;
namespace {

bool IsNumber(const std::string& s) {
  return !s.empty() && s.size() < 19 &&
         std::all_of(s.begin(), s.end(), [](char c) { return c >= '0' && c <= '9'; });
}

}  // namespace

bool VersionLess(const std::string& a, const std::string& b) {
  const bool na = IsNumber(a), nb = IsNumber(b);
  if (na && nb) return std::stoll(a) < std::stoll(b);
  if (na != nb) return na;  // numbered versions sort before named ones
  return a < b;
}

StatusOr<std::vector<ModelSpec>> ScanModelRepository(const std::string& root) {
  std::error_code error;
  if (!fs::is_directory(root, error)) {
    return NotFoundError("model repository '" + root + "' is not a directory");
  }
  std::vector<ModelSpec> specs;
  std::error_code ignored;  // per-entry checks: a missing file is not a listing error
  for (const auto& model_dir : fs::directory_iterator(root, error)) {
    if (!model_dir.is_directory(ignored)) continue;
    const std::string name = model_dir.path().filename().string();
    if (!IsValidModelName(name)) {
      spdlog::warn("model repository: skipping '{}': not a valid model name", name);
      continue;
    }
    std::string best_version;
    for (const auto& version_dir : fs::directory_iterator(model_dir.path(), error)) {
      if (!version_dir.is_directory(ignored)) continue;
      const std::string version = version_dir.path().filename().string();
      if (!IsValidVersionLabel(version)) {
        spdlog::warn("model repository: skipping {}/{}: not a valid version label", name, version);
        continue;
      }
      if (!fs::is_regular_file(version_dir.path() / kRepositoryModelFileName, ignored)) {
        spdlog::warn("model repository: skipping {}/{}: no {}", name, version,
                     kRepositoryModelFileName);
        continue;
      }
      if (best_version.empty() || VersionLess(best_version, version)) best_version = version;
    }
    if (best_version.empty()) continue;
    specs.push_back({name, best_version,
                     (model_dir.path() / best_version / kRepositoryModelFileName).string()});
  }
  if (error) return UnavailableError("cannot list model repository '" + root + "': " + error.message());
  std::sort(specs.begin(), specs.end(),
            [](const ModelSpec& a, const ModelSpec& b) { return a.name < b.name; });
  return specs;
}

}  // namespace cpfloc::server
