// A COLMAP text model (cameras.txt, images.txt, points3D.txt as three parts of one input).
#include "colmap/reconstruction_io.h"
#include "fuzz/fuzz_input.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  (void)cpfloc::colmap::ReadReconstructionText(cpfloc::fuzz::WriteColmapModel(data, size, "text", ".txt"));
  return 0;
}
