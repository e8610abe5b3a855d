// A serialized LocalizeRequest as the server receives it: parse, request conversion and
// validation, then the localizer on the castle model, as a worker runs it. The model is
// $CPFLOC_FUZZ_MODEL (scripts/fuzz.sh builds it once), else built here from the castle data set
// ($CPFLOC_DATASETS or ../shared/datasets beside $CPFLOC_SOURCE_DIR).
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <string>

#include "build/model_builder.h"
#include "server/model_loader.h"
#include "server/request_conversion.h"

namespace {

std::shared_ptr<const cpfloc::server::LoadedModel> g_model;

// Builds the castle model into a temporary file; "" when the data set is missing.
std::string BuildCastleModel() {
  const char* datasets = std::getenv("CPFLOC_DATASETS");
  const char* source = std::getenv("CPFLOC_SOURCE_DIR");
  const std::string root = datasets != nullptr ? datasets : std::string(source != nullptr ? source : ".") + "/../shared/datasets";
  const std::string dataset = root + "/strecha_castle_p30";
  cpfloc::BuildOptions options;
  options.sparse_dir = dataset + "/map";
  options.database_path = dataset + "/map/database.db";
  options.out_path = "/tmp/cpfloc-fuzz-castle-" + std::to_string(getpid()) + ".cpfm";
  const auto built = cpfloc::BuildModel(options);
  if (!built.ok()) {
    std::fprintf(stderr, "cannot build the castle model from %s: %s\n", dataset.c_str(),
                 built.status().ToString().c_str());
    return "";
  }
  return options.out_path;
}

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  const char* given = std::getenv("CPFLOC_FUZZ_MODEL");
  const std::string built = given == nullptr ? BuildCastleModel() : "";
  const std::string path = given != nullptr ? given : built;
  if (path.empty()) std::exit(1);
  cpfloc::server::ModelLoaderOptions options;
  auto loaded = cpfloc::server::ModelLoader(options).Load({"castle", "1", path});
  if (!built.empty()) unlink(built.c_str());  // mapped: the file can go
  if (!loaded.ok()) {
    std::fprintf(stderr, "cannot load %s: %s\n", path.c_str(), loaded.status().ToString().c_str());
    std::exit(1);
  }
  g_model = *loaded;
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  cpfloc::v1::LocalizeRequest request;
  if (!request.ParseFromArray(data, static_cast<int>(size))) return 0;
  cpfloc::server::ConvertedRequest converted;
  const cpfloc::server::RequestLimits limits;
  if (!cpfloc::server::ConvertRequest(request, g_model->localizer->options(), limits, &converted).ok()) {
    return 0;
  }
  auto result = g_model->localizer->Localize(converted.query, converted.options);
  if (result.ok()) {
    cpfloc::v1::LocalizeResponse response;
    cpfloc::server::FillResponse(*result, request.return_inliers(), &response);
    (void)response.SerializeAsString();
  }
  return 0;
}
