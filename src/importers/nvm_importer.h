// VisualSFM NVM_V3 reconstructions (the format of Aachen Day-Night): per camera
// `file focal qw qx qy qz cx cy cz radial 0` (rotation world->camera, camera centre), per point
// `x y z r g b n (image feature mx my)*` with measurements relative to the principal point
// (x right, y down). Only the first model of a multi-model file is read. Features come from
// Lowe .key files beside the images (VisualSFM's binary .sift files are not supported).
//
// NVM's distortion r undistorts measurements: m_u = m_d (1 + r |m_d|^2) in pixels. COLMAP's
// SIMPLE_RADIAL distorts normalized coordinates: u_d = u (1 + k |u|^2); to first order
// k = -r f^2, which is what the importer writes (exact for r = 0, the usual Aachen case).
#pragma once

#include <string>
#include <vector>

#include "importers/imported_scene.h"
#include "util/status.h"

namespace cpfloc::importers {

struct NvmScene {
  std::vector<SourceImage> images;
  std::vector<SourcePoint> points;
};

// Image paths are relative to `base_dir` (default: the NVM file's folder). Errors name the
// file and line.
StatusOr<NvmScene> ReadNvm(const std::string& nvm_path, const std::string& base_dir = "");

StatusOr<ImportReport> ImportNvm(const std::string& nvm_path, const std::string& out_dir);

}  // namespace cpfloc::importers
