#include "features/query_source.h"

#include <algorithm>
#include <filesystem>

#include "util/descriptor.h"

namespace cpfloc {

StatusOr<std::unique_ptr<QuerySource>> QuerySource::Open(const std::string& path,
                                                         const SiftExtractionOptions& sift) {
  std::unique_ptr<QuerySource> source(new QuerySource());
  source->path_ = path;
  source->sift_ = sift;
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec)) return source;
  if (!std::filesystem::exists(path, ec)) {
    return NotFoundError("query features '" + path + "' is neither a database nor a folder of images");
  }
  CPFLOC_ASSIGN_OR_RETURN(source->database_, colmap::FeatureDatabase::OpenReadOnly(path));
  CPFLOC_ASSIGN_OR_RETURN(const auto images, source->database_->ReadImages());
  for (const auto& image : images) source->images_by_name_[image.name] = image;
  CPFLOC_ASSIGN_OR_RETURN(const auto cameras, source->database_->ReadCameras());
  for (const auto& camera : cameras) source->cameras_by_id_[camera.camera_id] = camera;
  return source;
}

StatusOr<Query> QuerySource::Load(const colmap::QueryEntry& entry) const {
  Query query;
  if (entry.camera) {
    query.image_width = static_cast<uint32_t>(entry.camera->width);
    query.image_height = static_cast<uint32_t>(entry.camera->height);
    query.intrinsics = QueryIntrinsics{static_cast<int>(entry.camera->model), entry.camera->params};
  }
  if (database_ == nullptr) {
    const std::string image_path = (std::filesystem::path(path_) / entry.name).string();
    CPFLOC_ASSIGN_OR_RETURN(ExtractedFeatures features, ExtractRootSift(image_path, sift_));
    if (query.image_width == 0) {
      query.image_width = features.image_width;
      query.image_height = features.image_height;
    } else if (query.image_width != features.image_width ||
               query.image_height != features.image_height) {
      return InvalidArgumentError("image '" + image_path + "' is " +
                                  std::to_string(features.image_width) + "x" +
                                  std::to_string(features.image_height) +
                                  " but the query list says " + std::to_string(query.image_width) +
                                  "x" + std::to_string(query.image_height));
    }
    query.keypoints_xy = std::move(features.keypoints_xy);
    query.descriptors = std::move(features.descriptors);
    return query;
  }
  const auto it = images_by_name_.find(entry.name);
  if (it == images_by_name_.end()) {
    return NotFoundError("image '" + entry.name + "' is not in database " + path_);
  }
  std::lock_guard<std::mutex> lock(database_mutex_);
  CPFLOC_ASSIGN_OR_RETURN(const colmap::Keypoints keypoints, database_->ReadKeypoints(it->second.image_id));
  CPFLOC_ASSIGN_OR_RETURN(colmap::Descriptors descriptors, database_->ReadDescriptors(it->second.image_id));
  if (keypoints.num_keypoints != descriptors.num_descriptors) {
    return InvalidArgumentError("image '" + entry.name + "' in " + path_ + " has " +
                                std::to_string(keypoints.num_keypoints) + " keypoints but " +
                                std::to_string(descriptors.num_descriptors) + " descriptors");
  }
  if (query.image_width == 0) {
    const auto camera = cameras_by_id_.find(it->second.camera_id);
    if (camera == cameras_by_id_.end()) {
      return NotFoundError("image '" + entry.name + "' names camera " +
                           std::to_string(it->second.camera_id) + " not in " + path_ +
                           "; give the image size in the query list");
    }
    query.image_width = static_cast<uint32_t>(camera->second.width);
    query.image_height = static_cast<uint32_t>(camera->second.height);
  }
  query.keypoints_xy.reserve(2ull * keypoints.num_keypoints);
  for (uint32_t i = 0; i < keypoints.num_keypoints; ++i) {
    query.keypoints_xy.push_back(keypoints.x(i));
    query.keypoints_xy.push_back(keypoints.y(i));
  }
  query.descriptors = std::move(descriptors.data);
  // A database of plain L2-normalised SIFT (COLMAP's other normalisation) is converted, with the
  // detection the builder applies to map databases; the localizer accepts only RootSIFT.
  if (keypoints.num_keypoints > 0 &&
      DetectDescriptorKind(query.descriptors, keypoints.num_keypoints) == DescriptorKind::kSift) {
    uint8_t converted[kDescriptorDim];
    for (uint32_t i = 0; i < keypoints.num_keypoints; ++i) {
      uint8_t* row = query.descriptors.data() + static_cast<size_t>(i) * kDescriptorDim;
      SiftToRootSift(row, converted);
      std::copy_n(converted, kDescriptorDim, row);
    }
  }
  return query;
}

}  // namespace cpfloc
