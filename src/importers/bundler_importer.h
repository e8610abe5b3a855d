// Bundler reconstructions (Snavely's bundle.out v0.3 + list.txt + Lowe .key files; the format
// of Dubrovnik6K). Bundler's camera looks down -z with image y up and measurements relative to
// the image centre; the importer turns that into COLMAP's convention (R' = diag(1,-1,-1) R,
// t' = diag(1,-1,-1) t, y down), one RADIAL camera (f, cx, cy, k1, k2) per image (Bundler's
// distortion is COLMAP's RADIAL on normalized coordinates). Cameras with f = 0 are not
// registered and are left out.
#pragma once

#include <string>
#include <vector>

#include "importers/imported_scene.h"
#include "util/status.h"

namespace cpfloc::importers {

struct BundlerScene {
  std::vector<SourceImage> images;
  std::vector<SourcePoint> points;
};

// `bundle_path`: bundle.out; `list_path`: list.txt (first token of each line: the image path,
// relative to `base_dir`, whose .key file holds its features). Errors name the file and line.
StatusOr<BundlerScene> ReadBundler(const std::string& bundle_path, const std::string& list_path,
                                   const std::string& base_dir);

// DIR/bundle.out (or DIR/bundle/bundle.out) and DIR/list.txt -> COLMAP text + database in OUT.
StatusOr<ImportReport> ImportBundler(const std::string& dir, const std::string& out_dir);

}  // namespace cpfloc::importers
