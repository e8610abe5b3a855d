#include "server/model_repository.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <filesystem>
#include <string_view>
#include <system_error>

namespace cpfloc::server {
namespace fs = std::filesystem;
namespace {

bool IsNumber(const std::string& s) {
  return !s.empty() && std::all_of(s.begin(), s.end(), [](char c) { return c >= '0' && c <= '9'; });
}

// The digits without leading zeros ("007" -> "7", "0" -> "0").
std::string_view Canonical(const std::string& digits) {
  const size_t first = digits.find_first_not_of('0');
  return first == std::string::npos ? std::string_view(digits).substr(digits.size() - 1)
                                    : std::string_view(digits).substr(first);
}

// -1, 0, 1 as the numbers the digit strings spell compare (any length).
int CompareNumbers(const std::string& a, const std::string& b) {
  const std::string_view x = Canonical(a), y = Canonical(b);
  if (x.size() != y.size()) return x.size() < y.size() ? -1 : 1;
  const int c = x.compare(y);
  return c < 0 ? -1 : c > 0 ? 1 : 0;
}

}  // namespace

bool VersionLess(const std::string& a, const std::string& b) {
  const bool na = IsNumber(a), nb = IsNumber(b);
  if (na != nb) return na;  // numbered versions sort before named ones
  if (na) {
    const int c = CompareNumbers(a, b);
    if (c != 0) return c < 0;
  }
  return a < b;  // names, and the tie of equal numbers spelled differently ("01" < "1")
}

bool VersionsAmbiguous(const std::string& a, const std::string& b) {
  return a != b && IsNumber(a) && IsNumber(b) && CompareNumbers(a, b) == 0;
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
    std::vector<std::string> versions;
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
      versions.push_back(version);
    }
    // Sorted, the choice does not depend on the directory order; a number spelled twice
    // ("1" and "01") is ambiguous and neither folder is served.
    std::sort(versions.begin(), versions.end(), VersionLess);
    std::string best_version;
    for (size_t i = versions.size(); i-- > 0;) {
      const bool ambiguous = (i + 1 < versions.size() && VersionsAmbiguous(versions[i], versions[i + 1])) ||
                             (i > 0 && VersionsAmbiguous(versions[i - 1], versions[i]));
      if (!ambiguous) {
        best_version = versions[i];
        break;
      }
      spdlog::warn("model repository: skipping {}/{}: another folder spells the same version number "
                   "(remove one of them)", name, versions[i]);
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
