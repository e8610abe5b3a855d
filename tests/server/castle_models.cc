#include "server/castle_models.h"

#include <filesystem>
#include <mutex>

#include "build/model_builder.h"
#include "test_support/datasets.h"

namespace cpfloc::testing {

const CastleModels& GetCastleModels(const std::string& dataset) {
  static std::once_flag once;
  // Removes the built files when the test process exits.
  static struct Owner {
    CastleModels models;
    ~Owner() {
      std::error_code ignored;
      if (!models.directory.empty()) std::filesystem::remove_all(models.directory, ignored);
    }
  } owner;
  CastleModels& models = owner.models;
  std::call_once(once, [&] {
    models.directory = MakeTempDir("cpfloc-server-test");
    BuildOptions options;
    options.sparse_dir = dataset + "/map";
    options.database_path = dataset + "/map/database.db";
    options.out_path = models.directory + "/castle.cpfm";
    auto built = BuildModel(options);
    if (!built.ok()) {
      models.error = built.status().ToString();
      return;
    }
    models.castle_path = options.out_path;
    options.out_path = models.directory + "/castle_alt.cpfm";
    options.num_words = 400;
    options.signature_bits = 128;
    options.seed = 7;
    built = BuildModel(options);
    if (!built.ok()) {
      models.error = built.status().ToString();
      return;
    }
    models.castle_alt_path = options.out_path;
    auto queries = colmap::ReadQueryList(dataset + "/queries/queries_with_intrinsics.txt");
    if (!queries.ok()) {
      models.error = queries.status().ToString();
      return;
    }
    models.queries = *queries;
    auto source = QuerySource::Open(dataset + "/queries/query_features.db");
    if (!source.ok()) {
      models.error = source.status().ToString();
      return;
    }
    for (const auto& entry : models.queries) {
      auto query = (*source)->Load(entry);
      if (!query.ok()) {
        models.error = query.status().ToString();
        return;
      }
      models.loaded_queries.push_back(std::move(query).value());
    }
  });
  return models;
}

}  // namespace cpfloc::testing
