// Lowe's SIFT keypoint files (.key), the feature format of Bundler datasets such as Dubrovnik:
// a header `N 128`, then per keypoint `row col scale orientation` and 128 integers in 0..255.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "util/status.h"

namespace cpfloc::importers {

struct LoweKeypoints {
  // x y per keypoint in COLMAP's pixel convention ((0, 0) = top-left corner of the top-left
  // pixel): Lowe's (col, row) address pixel centres, so x = col + 0.5, y = row + 0.5.
  std::vector<float> xy;
  std::vector<float> scale;
  std::vector<float> orientation;
  std::vector<uint8_t> descriptors;  // 128 per keypoint, as in the file (plain SIFT)
  size_t size() const { return scale.size(); }
};

// Errors name the file and the keypoint: a bad header, a descriptor length other than 128,
// a value outside 0..255, a non-finite coordinate, a truncated file.
StatusOr<LoweKeypoints> ReadLoweKeyFile(const std::string& path);
Status WriteLoweKeyFile(const LoweKeypoints& keypoints, const std::string& path);

}  // namespace cpfloc::importers
