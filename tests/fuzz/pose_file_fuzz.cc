// Pose files ("name qw qx qy qz tx ty tz") through the reader.
#include "colmap/pose_file.h"
#include "fuzz/fuzz_input.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = cpfloc::fuzz::ScratchDir() + "/poses.txt";
  cpfloc::fuzz::WriteFile(path, std::string_view(reinterpret_cast<const char*>(data), size));
  (void)cpfloc::colmap::ReadPoseFile(path);
  return 0;
}
