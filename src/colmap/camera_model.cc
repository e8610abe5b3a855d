// Names and parameter counts of COLMAP's camera models (src/colmap/sensor/models.h upstream).
#include <array>

#include "colmap/reconstruction_io.h"

namespace cpfloc::colmap {
namespace {

struct ModelInfo {
  CameraModelId id;
  const char* name;
  int num_params;
};

// Indexed by the numeric id, which is what binary files and the database store.
constexpr std::array<ModelInfo, 11> kModels{{
    {CameraModelId::kSimplePinhole, "SIMPLE_PINHOLE", 3},  // f cx cy
    {CameraModelId::kPinhole, "PINHOLE", 4},               // fx fy cx cy
    {CameraModelId::kSimpleRadial, "SIMPLE_RADIAL", 4},    // f cx cy k
    {CameraModelId::kRadial, "RADIAL", 5},                 // f cx cy k1 k2
    {CameraModelId::kOpenCV, "OPENCV", 8},                 // fx fy cx cy k1 k2 p1 p2
    {CameraModelId::kOpenCVFisheye, "OPENCV_FISHEYE", 8},  // fx fy cx cy k1 k2 k3 k4
    {CameraModelId::kFullOpenCV, "FULL_OPENCV", 12},       // fx fy cx cy k1 k2 p1 p2 k3..k6
    {CameraModelId::kFOV, "FOV", 5},                       // fx fy cx cy omega
    {CameraModelId::kSimpleRadialFisheye, "SIMPLE_RADIAL_FISHEYE", 4},  // f cx cy k
    {CameraModelId::kRadialFisheye, "RADIAL_FISHEYE", 5},               // f cx cy k1 k2
    {CameraModelId::kThinPrismFisheye, "THIN_PRISM_FISHEYE",
     12},  // fx fy cx cy k1 k2 p1 p2 k3 k4 sx1 sy1
}};

const ModelInfo* Find(CameraModelId id) {
  const int index = static_cast<int>(id);
  if (index < 0 || index >= static_cast<int>(kModels.size())) return nullptr;
  return &kModels[static_cast<size_t>(index)];
}

}  // namespace

const char* CameraModelName(CameraModelId id) {
  const ModelInfo* info = Find(id);
  return info != nullptr ? info->name : "UNKNOWN";
}

StatusOr<CameraModelId> CameraModelFromName(const std::string& name) {
  for (const ModelInfo& info : kModels) {
    if (name == info.name) return info.id;
  }
  return InvalidArgumentError("unknown camera model '" + name +
                              "' (expected one of COLMAP's: SIMPLE_PINHOLE, PINHOLE, "
                              "SIMPLE_RADIAL, RADIAL, OPENCV, OPENCV_FISHEYE, FULL_OPENCV, FOV, "
                              "SIMPLE_RADIAL_FISHEYE, RADIAL_FISHEYE, THIN_PRISM_FISHEYE)");
}

StatusOr<CameraModelId> CameraModelFromId(int64_t id) {
  if (id < 0 || id >= static_cast<int64_t>(kModels.size())) {
    return InvalidArgumentError("unknown camera model id " + std::to_string(id) +
                                " (COLMAP's ids are 0.." + std::to_string(kModels.size() - 1) +
                                ")");
  }
  return kModels[static_cast<size_t>(id)].id;
}

int CameraModelNumParams(CameraModelId id) {
  const ModelInfo* info = Find(id);
  return info != nullptr ? info->num_params : -1;
}

}  // namespace cpfloc::colmap
