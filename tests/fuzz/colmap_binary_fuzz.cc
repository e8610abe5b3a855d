// A COLMAP binary model (cameras.bin, images.bin, points3D.bin as three parts of one input).
#include "colmap/reconstruction_io.h"
#include "fuzz/fuzz_input.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  (void)cpfloc::colmap::ReadReconstructionBinary(cpfloc::fuzz::WriteColmapModel(data, size, "binary", ".bin"));
  return 0;
}
