// hloc query lists ("name [MODEL w h params...]") through the reader.
#include "colmap/query_list.h"
#include "fuzz/fuzz_input.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = cpfloc::fuzz::ScratchDir() + "/queries.txt";
  cpfloc::fuzz::WriteFile(path, std::string_view(reinterpret_cast<const char*>(data), size));
  (void)cpfloc::colmap::ReadQueryList(path);
  return 0;
}
