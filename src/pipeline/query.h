// One localization request: the image's size, its keypoints and RootSIFT descriptors, and
// optionally its intrinsics. Keypoints are pixels with (0, 0) at the top-left corner of the
// top-left pixel (COLMAP's convention; OpenCV keypoints need +0.5).
#pragma once

#include <cstdint>
#include <optional>
#include <span>
#include <vector>

#include "util/status.h"

namespace cpfloc {

struct QueryIntrinsics {
  int colmap_model_id = 0;     // SIMPLE_PINHOLE 0, PINHOLE 1, SIMPLE_RADIAL 2, RADIAL 3, OPENCV 4
  std::vector<double> params;  // in COLMAP's order for that model
};

// Views; the caller keeps the arrays alive during Localize.
struct QueryView {
  uint32_t image_width = 0;
  uint32_t image_height = 0;
  std::span<const float> keypoints_xy;   // 2 per feature
  std::span<const uint8_t> descriptors;  // 128 per feature, RootSIFT
  const QueryIntrinsics* intrinsics = nullptr;  // optional
  size_t num_features() const { return keypoints_xy.size() / 2; }
};

// A query that owns its arrays (tools, tests).
struct Query {
  uint32_t image_width = 0;
  uint32_t image_height = 0;
  std::vector<float> keypoints_xy;
  std::vector<uint8_t> descriptors;
  std::optional<QueryIntrinsics> intrinsics;

  QueryView view() const {
    return {image_width, image_height, keypoints_xy, descriptors,
            intrinsics ? &*intrinsics : nullptr};
  }
};

// InvalidArgument naming the field, the value and the limit: no features, keypoint / descriptor
// count mismatch, NaN or infinite coordinates, keypoints outside the image, image size out of
// range, too many features.
Status ValidateQuery(const QueryView& query, uint32_t max_features, uint32_t max_image_dimension);

}  // namespace cpfloc
