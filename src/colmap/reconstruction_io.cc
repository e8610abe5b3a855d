// Format dispatch for COLMAP sparse models; the readers live in reconstruction_text.cc and
// reconstruction_binary.cc. Extra files of newer COLMAP (rigs.*, frames.*, project.ini) are
// ignored.
#include "colmap/reconstruction_io.h"

#include <filesystem>

namespace cpfloc::colmap {
namespace {

bool AllExist(const std::filesystem::path& folder, const char* extension, std::string* missing) {
  bool all = true;
  for (const char* stem : {"cameras", "images", "points3D"}) {
    const std::filesystem::path file = folder / (std::string(stem) + extension);
    std::error_code ec;
    if (!std::filesystem::is_regular_file(file, ec)) {
      all = false;
      if (!missing->empty()) *missing += ", ";
      *missing += file.filename().string();
    }
  }
  return all;
}

}  // namespace

StatusOr<Reconstruction> ReadReconstruction(const std::string& dir, ModelFormat format) {
  std::error_code ec;
  if (!std::filesystem::is_directory(dir, ec)) {
    return NotFoundError("model folder '" + dir + "' does not exist or is not a folder");
  }
  switch (format) {
    case ModelFormat::kText:
      return ReadReconstructionText(dir);
    case ModelFormat::kBinary:
      return ReadReconstructionBinary(dir);
    case ModelFormat::kAuto:
      break;
  }
  std::string missing_binary;
  std::string missing_text;
  if (AllExist(dir, ".bin", &missing_binary)) return ReadReconstructionBinary(dir);
  if (AllExist(dir, ".txt", &missing_text)) return ReadReconstructionText(dir);
  return NotFoundError("'" + dir + "' holds no complete COLMAP model: binary lacks " +
                       missing_binary + "; text lacks " + missing_text);
}

}  // namespace cpfloc::colmap
