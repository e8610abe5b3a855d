// Locating the real datasets of ../shared/datasets from tests.
#pragma once

#include <string>

namespace cpfloc::testing {

// $CPFLOC_DATASETS, or ../shared/datasets relative to the source tree.
std::string DatasetsRoot();

// Path to a dataset folder, or "" when it is missing. When missing, the caller should use
// CPFLOC_REQUIRE_DATASET, which fails under CI (CI=true) and skips with a message elsewhere.
std::string DatasetPath(const std::string& name);

bool RunningUnderCi();

// A fresh empty directory under the system temp dir, removed by the caller's TearDown if wanted.
std::string MakeTempDir(const std::string& prefix);

}  // namespace cpfloc::testing

// Use inside a TEST body: binds `var` to the dataset's path or fails/skips.
#define CPFLOC_REQUIRE_DATASET(var, name)                                                     \
  const std::string var = ::cpfloc::testing::DatasetPath(name);                              \
  if (var.empty()) {                                                                          \
    if (::cpfloc::testing::RunningUnderCi()) {                                                \
      FAIL() << "dataset '" << name << "' missing under " << ::cpfloc::testing::DatasetsRoot() \
             << " (required when CI=true)";                                                   \
    } else {                                                                                  \
      GTEST_SKIP() << "dataset '" << name << "' not found under "                            \
                   << ::cpfloc::testing::DatasetsRoot() << "; set CPFLOC_DATASETS";           \
    }                                                                                         \
  }
