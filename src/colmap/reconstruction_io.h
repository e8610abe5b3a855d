// Readers and writers of COLMAP sparse models, text (cameras.txt, images.txt, points3D.txt) and
// binary (cameras.bin, images.bin, points3D.bin). Other files in the folder (COLMAP >= 3.9 adds
// e.g. rigs / frames, project.ini) are ignored.
//
// COLMAP 3.12 introduced rigs and frames (rigs.txt/.bin, frames.txt/.bin): an image's pose is then
// stored as its frame's pose composed with the camera's sensor_from_rig. images.txt/.bin keep the
// same records (cam_from_world of every image), so a single-camera model, which is every model
// cpfloc builds from, reads the same; the rig files are not read.
//
// Readers validate the whole model and fail with a Status whose message names the file and the
// line (text) or record index and byte offset (binary): unknown camera ids, track elements that
// name an unknown image or a point2D index out of range, point2D <-> track disagreements, empty
// tracks, duplicate ids, malformed or non-finite numbers, truncated files.
#pragma once

#include <cstdint>
#include <string>

#include "colmap/reconstruction.h"
#include "util/status.h"

namespace cpfloc::colmap {

enum class ModelFormat { kAuto, kText, kBinary };

// kAuto picks binary when cameras.bin, images.bin and points3D.bin exist, else text.
StatusOr<Reconstruction> ReadReconstruction(const std::string& dir,
                                            ModelFormat format = ModelFormat::kAuto);
// The format-specific readers (ReadReconstruction dispatches to one of them).
StatusOr<Reconstruction> ReadReconstructionText(const std::string& dir);
StatusOr<Reconstruction> ReadReconstructionBinary(const std::string& dir);
// Writers create `dir` if needed and overwrite the three files. Doubles are written so that they
// read back bitwise identical (shortest round-trip text form; raw bytes in binary).
Status WriteReconstructionText(const Reconstruction& reconstruction, const std::string& dir);
Status WriteReconstructionBinary(const Reconstruction& reconstruction, const std::string& dir);

// Name of a camera model as COLMAP spells it ("SIMPLE_RADIAL"), and back. An id outside the
// enum gives "UNKNOWN".
const char* CameraModelName(CameraModelId id);
StatusOr<CameraModelId> CameraModelFromName(const std::string& name);
// The model of a numeric id (binary files, database); INVALID_ARGUMENT outside 0..10.
StatusOr<CameraModelId> CameraModelFromId(int64_t id);
// Number of parameters of a camera model (SIMPLE_RADIAL: 4); -1 for an id outside the enum.
int CameraModelNumParams(CameraModelId id);

}  // namespace cpfloc::colmap
