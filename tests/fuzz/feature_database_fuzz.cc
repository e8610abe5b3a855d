// A mutated COLMAP SQLite feature database through every reader the build and the query
// source use.
#include <unistd.h>

#include "colmap/database.h"
#include "fuzz/fuzz_input.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = cpfloc::fuzz::ScratchDir() + "/database.db";
  unlink((path + "-journal").c_str());
  cpfloc::fuzz::WriteFile(path, std::string_view(reinterpret_cast<const char*>(data), size));
  auto db = cpfloc::colmap::FeatureDatabase::OpenReadOnly(path);
  if (!db.ok()) return 0;
  (void)(*db)->ReadCameras();
  auto images = (*db)->ReadImages();
  (void)(*db)->ReadKeypointImageIds();
  (void)(*db)->ReadDescriptorImageIds();
  if (images.ok()) {
    size_t read = 0;
    for (const auto& image : *images) {
      if (++read > 16) break;  // bounded work per input
      (void)(*db)->ReadKeypoints(image.image_id);
      (void)(*db)->ReadDescriptors(image.image_id);
    }
  }
  return 0;
}
