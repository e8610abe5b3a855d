// Readers and writers of COLMAP sparse models, text (cameras.txt, images.txt, points3D.txt) and
// binary (cameras.bin, images.bin, points3D.bin). Other files in the folder (COLMAP >= 3.9 adds
// e.g. rigs / frames, project.ini) are ignored.
#pragma once

#include <string>

#include "colmap/reconstruction.h"
#include "util/status.h"

namespace cpfloc::colmap {

enum class ModelFormat { kAuto, kText, kBinary };

// kAuto picks binary when cameras.bin, images.bin and points3D.bin exist, else text.
StatusOr<Reconstruction> ReadReconstruction(const std::string& dir,
                                            ModelFormat format = ModelFormat::kAuto);
Status WriteReconstructionText(const Reconstruction& reconstruction, const std::string& dir);
Status WriteReconstructionBinary(const Reconstruction& reconstruction, const std::string& dir);

// Name of a camera model as COLMAP spells it ("SIMPLE_RADIAL"), and back.
const char* CameraModelName(CameraModelId id);
StatusOr<CameraModelId> CameraModelFromName(const std::string& name);
// Number of parameters of a camera model (SIMPLE_RADIAL: 4).
int CameraModelNumParams(CameraModelId id);

}  // namespace cpfloc::colmap
