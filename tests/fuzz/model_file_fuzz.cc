// A model file through the loader (structure, then with checksums as `inspect --verify`), the
// inspection report and the copy back into arrays.
#include "fuzz/fuzz_input.h"
#include "model/inspect.h"
#include "model/model.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = cpfloc::fuzz::ScratchDir() + "/model.cpfm";
  cpfloc::fuzz::WriteFile(path, std::string_view(reinterpret_cast<const char*>(data), size));
  for (const bool verify : {false, true}) {
    cpfloc::ModelOpenOptions options;
    options.verify_checksums = verify;
    auto model = cpfloc::Model::Open(path, options);
    if (!model.ok()) continue;
    const cpfloc::InspectReport report = cpfloc::BuildInspectReport(**model);
    (void)cpfloc::RenderInspectText(report);
    (void)cpfloc::RenderInspectJson(report).dump();
    (void)cpfloc::ReadModelContent(**model);
  }
  return 0;
}
