// One localization request: the image's size, its keypoints and RootSIFT descriptors, and
// optionally its intrinsics. Keypoints are pixels with (0, 0) at the top-left corner of the
// top-left pixel (COLMAP's convention; OpenCV keypoints need +0.5).
#pragma once

#include <cstdint>
#include <optional>
#include <span>
#include <vector>

#include "pipeline/location_prior.h"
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
  const LocationPrior* prior = nullptr;         // optional pose prior
  size_t num_features() const { return keypoints_xy.size() / 2; }
};

// A query that owns its arrays (tools, tests).
struct Query {
  uint32_t image_width = 0;
  uint32_t image_height = 0;
  std::vector<float> keypoints_xy;
  std::vector<uint8_t> descriptors;
  std::optional<QueryIntrinsics> intrinsics;
  std::optional<LocationPrior> prior;

  QueryView view() const {
    return {image_width, image_height, keypoints_xy, descriptors,
            intrinsics ? &*intrinsics : nullptr, prior ? &*prior : nullptr};
  }
};

// InvalidArgument naming the field, the value and the limit: no features, keypoint / descriptor
// count mismatch, NaN or infinite coordinates, keypoints outside the image, image size out of
// range, too many features, descriptors that are not RootSIFT (ValidateRootSiftDescriptors).
Status ValidateQuery(const QueryView& query, uint32_t max_features, uint32_t max_image_dimension);

// The kind check needs enough rows for its majority vote; it samples at most this many.
inline constexpr size_t kMinDescriptorsForKindCheck = 32;
inline constexpr size_t kDescriptorsSampledForKindCheck = 256;

// `count` descriptors of 128 bytes. InvalidArgument when every row is all zeros, or when they
// are plain L2-normalised SIFT: the majority of up to 256 evenly spaced non-zero rows below
// kRootSiftL1L2Threshold (voted on from 32 non-zero descriptors on). Single all-zero rows are
// allowed: real extractors emit them (COLMAP, south_building query P1180175); the localizer
// leaves them out of matching and counts them (CascadeDiagnostics::num_zero_descriptors).
Status ValidateRootSiftDescriptors(std::span<const uint8_t> descriptors, size_t count);

// True for a descriptor whose 128 bytes are all 0.
bool IsZeroDescriptor(const uint8_t* row);

}  // namespace cpfloc
