#include "pipeline/query.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <string>

#include "util/descriptor.h"

namespace cpfloc {

bool IsZeroDescriptor(const uint8_t* row) {
  uint64_t any = 0;
  for (int k = 0; k < kDescriptorDim; k += 8) {
    uint64_t word;
    std::memcpy(&word, row + k, sizeof(word));
    any |= word;
  }
  return any == 0;
}

Status ValidateRootSiftDescriptors(std::span<const uint8_t> descriptors, size_t count) {
  size_t zero = 0;
  for (size_t i = 0; i < count; ++i) zero += IsZeroDescriptor(descriptors.data() + i * kDescriptorDim);
  if (count > 0 && zero == count) {
    return InvalidArgumentError("all " + std::to_string(count) +
                                " descriptors are all zeros; descriptors must be RootSIFT vectors");
  }
  // Plain (L2-normalised) SIFT has the norm of RootSIFT but not its flatness: the L1 / L2 vote
  // the builder uses on map databases (util/descriptor.h), on evenly spaced non-zero rows.
  if (count - zero < kMinDescriptorsForKindCheck) return Status::Ok();
  const size_t sampled = std::min(count, kDescriptorsSampledForKindCheck);
  size_t voted = 0, below = 0;
  for (size_t s = 0; s < sampled; ++s) {
    const uint8_t* row = descriptors.data() + (s * count / sampled) * kDescriptorDim;
    if (IsZeroDescriptor(row)) continue;
    ++voted;
    below += DescriptorL1L2Ratio(row) < kRootSiftL1L2Threshold;
  }
  if (2 * below > voted) {
    char threshold[16];
    std::snprintf(threshold, sizeof(threshold), "%.1f", kRootSiftL1L2Threshold);
    return InvalidArgumentError(
        "descriptors look like L2-normalised SIFT, not RootSIFT: " + std::to_string(below) +
        " of " + std::to_string(voted) + " sampled rows have an L1/L2 ratio below " + threshold +
        " (RootSIFT: about 8.7); convert them (L1-normalise, square root, round(512 v) capped "
        "at 255)");
  }
  return Status::Ok();
}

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
  CPFLOC_RETURN_IF_ERROR(ValidateRootSiftDescriptors(query.descriptors, n));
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
