#include "pipeline/query.h"

#include <cmath>
#include <string>

namespace cpfloc {

Status ValidateQuery(const QueryView& query, uint32_t max_features, uint32_t max_image_dimension) {
  if (query.image_width == 0 || query.image_height == 0 ||
      query.image_width > max_image_dimension || query.image_height > max_image_dimension) {
    return InvalidArgumentError("image size is " + std::to_string(query.image_width) + "x" +
                                std::to_string(query.image_height) +
                                "; width and height must be in [1, " +
                                std::to_string(max_image_dimension) + "]");
  }
  if (query.keypoints_xy.size() % 2 != 0) {
    return InvalidArgumentError("keypoints hold " + std::to_string(query.keypoints_xy.size()) +
                                " floats; need 2 (x, y) per keypoint");
  }
  const size_t n = query.keypoints_xy.size() / 2;
  if (n == 0) return InvalidArgumentError("the query has no features (0 keypoints)");
  if (query.descriptors.size() != n * 128) {
    return InvalidArgumentError(
        "descriptors hold " + std::to_string(query.descriptors.size()) + " bytes for " +
        std::to_string(n) + " keypoints; need 128 bytes per keypoint (" + std::to_string(n * 128) +
        ")");
  }
  if (n > max_features) {
    return InvalidArgumentError("the query has " + std::to_string(n) +
                                " features; the limit is " + std::to_string(max_features));
  }
  for (size_t i = 0; i < n; ++i) {
    const float x = query.keypoints_xy[2 * i], y = query.keypoints_xy[2 * i + 1];
    if (!std::isfinite(x) || !std::isfinite(y)) {
      return InvalidArgumentError("keypoint " + std::to_string(i) + " has a non-finite coordinate");
    }
    if (x < 0.0f || y < 0.0f || x > static_cast<float>(query.image_width) ||
        y > static_cast<float>(query.image_height)) {
      return InvalidArgumentError("keypoint " + std::to_string(i) + " (" + std::to_string(x) +
                                  ", " + std::to_string(y) + ") is outside the " +
                                  std::to_string(query.image_width) + "x" +
                                  std::to_string(query.image_height) + " image");
    }
  }
  return Status::Ok();
}

}  // namespace cpfloc
