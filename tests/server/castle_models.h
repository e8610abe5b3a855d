// Models and queries of the castle dataset for the server tests, built once per test process.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "colmap/query_list.h"
#include "features/query_source.h"
#include "pipeline/query.h"

namespace cpfloc::testing {

struct CastleModels {
  std::string directory;    // temp folder holding the files
  std::string castle_path;  // default build options
  std::string castle_alt_path;  // different vocabulary size and 128-bit signatures
  std::vector<colmap::QueryEntry> queries;
  std::vector<Query> loaded_queries;  // parallel to `queries`
  std::string error;        // non-empty when building failed
};

// Built on first use from `dataset` (the strecha_castle_p30 folder).
const CastleModels& GetCastleModels(const std::string& dataset);

}  // namespace cpfloc::testing
