#include "test_support/datasets.h"

#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <random>

namespace cpfloc::testing {

std::string DatasetsRoot() {
  if (const char* env = std::getenv("CPFLOC_DATASETS"); env != nullptr && *env != '\0') return env;
  const char* source = std::getenv("CPFLOC_SOURCE_DIR");
  const std::filesystem::path base = source != nullptr ? source : ".";
  return (base / ".." / "shared" / "datasets").lexically_normal().string();
}

std::string DatasetPath(const std::string& name) {
  const std::filesystem::path path = std::filesystem::path(DatasetsRoot()) / name;
  return std::filesystem::is_directory(path) ? path.string() : std::string();
}

bool RunningUnderCi() {
  const char* ci = std::getenv("CI");
  return ci != nullptr && std::string(ci) == "true";
}

std::string MakeTempDir(const std::string& prefix) {
  std::random_device rd;
  for (int attempt = 0; attempt < 100; ++attempt) {
    const auto path = std::filesystem::temp_directory_path() /
                      (prefix + "-" + std::to_string(rd()) + std::to_string(attempt));
    if (std::filesystem::create_directory(path)) return path.string();
  }
  throw std::runtime_error("cannot create a temp dir");
}

}  // namespace cpfloc::testing
