// SIFT features from an image file with OpenCV, as RootSIFT in COLMAP's keypoint convention.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "util/status.h"

namespace cpfloc {

struct SiftExtractionOptions {
  uint32_t max_features = 8000;       // strongest keypoints kept (0: all)
  double contrast_threshold = 0.02;   // OpenCV's default 0.04 misses weak façade texture
  double edge_threshold = 10.0;
  uint32_t max_image_size = 0;        // downscale so max(w, h) <= this (0: keep); keypoints are
                                      // reported in the original image's pixels
};

struct ExtractedFeatures {
  uint32_t image_width = 0;
  uint32_t image_height = 0;
  std::vector<float> keypoints_xy;   // (0, 0) = top-left corner of the top-left pixel
  std::vector<uint8_t> descriptors;  // RootSIFT, 128 per keypoint
};

// NotFound / InvalidArgument naming the file when it is missing or not a readable image.
StatusOr<ExtractedFeatures> ExtractRootSift(const std::string& image_path,
                                            const SiftExtractionOptions& options = {});

}  // namespace cpfloc
