#include "features/sift_extractor.h"

#include <algorithm>
#include <filesystem>
#include <opencv2/features2d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "util/descriptor.h"

namespace cpfloc {

StatusOr<ExtractedFeatures> ExtractRootSift(const std::string& image_path,
                                            const SiftExtractionOptions& options) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(image_path, ec)) {
    return NotFoundError("image '" + image_path + "' does not exist or is not a file");
  }
  cv::Mat image;
  try {
    image = cv::imread(image_path, cv::IMREAD_GRAYSCALE);
  } catch (const cv::Exception& e) {
    return InvalidArgumentError("image '" + image_path + "' cannot be decoded: " + e.what());
  }
  if (image.empty()) {
    return InvalidArgumentError("image '" + image_path +
                                "' cannot be decoded (not an image format OpenCV reads)");
  }
  ExtractedFeatures features;
  features.image_width = static_cast<uint32_t>(image.cols);
  features.image_height = static_cast<uint32_t>(image.rows);
  double scale = 1.0;
  if (options.max_image_size > 0 &&
      std::max(image.cols, image.rows) > static_cast<int>(options.max_image_size)) {
    scale = static_cast<double>(options.max_image_size) / std::max(image.cols, image.rows);
    cv::Mat resized;
    cv::resize(image, resized, cv::Size(), scale, scale, cv::INTER_AREA);
    image = resized;
  }
  std::vector<cv::KeyPoint> keypoints;
  cv::Mat descriptors;
  try {
    auto sift = cv::SIFT::create(static_cast<int>(options.max_features), 3,
                                 options.contrast_threshold, options.edge_threshold, 1.6);
    sift->detectAndCompute(image, cv::noArray(), keypoints, descriptors);
  } catch (const cv::Exception& e) {
    return InternalError("SIFT extraction failed on '" + image_path + "': " + e.what());
  }
  features.keypoints_xy.reserve(keypoints.size() * 2);
  features.descriptors.resize(keypoints.size() * kDescriptorDim);
  for (size_t i = 0; i < keypoints.size(); ++i) {
    // OpenCV puts (0, 0) at the centre of the top-left pixel; COLMAP at its corner.
    const float x = static_cast<float>((keypoints[i].pt.x + 0.5) / scale);
    const float y = static_cast<float>((keypoints[i].pt.y + 0.5) / scale);
    features.keypoints_xy.push_back(std::clamp(x, 0.0f, static_cast<float>(features.image_width)));
    features.keypoints_xy.push_back(std::clamp(y, 0.0f, static_cast<float>(features.image_height)));
    SiftToRootSift(descriptors.ptr<float>(static_cast<int>(i)),
                   features.descriptors.data() + i * kDescriptorDim);
  }
  return features;
}

}  // namespace cpfloc
