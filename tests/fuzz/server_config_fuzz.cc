// The server's YAML configuration through the parser, validation and model resolution.
#include "fuzz/fuzz_input.h"
#include "server/server_config.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  auto config = cpfloc::server::ParseServerConfig(text, "fuzz.yaml");
  if (config.ok()) {
    (void)config->Validate();
    // Model paths are not opened here (repositories would touch the file system).
    if (config->model_repository.empty()) (void)cpfloc::server::ResolveModels(*config);
  }
  return 0;
}
