#include "client/query_inputs.h"

#include <filesystem>

#include "colmap/reconstruction_io.h"

namespace cpfloc::client {

StatusOr<std::optional<colmap::Camera>> CameraFromFlags(const std::string& model_name,
                                                        const std::vector<double>& params) {
  if (model_name.empty() && params.empty()) return std::optional<colmap::Camera>();
  if (model_name.empty()) {
    return InvalidArgumentError("--camera-params given without --camera-model (e.g. SIMPLE_RADIAL)");
  }
  auto model = colmap::CameraModelFromName(model_name);
  if (!model.ok() || static_cast<int>(*model) > static_cast<int>(colmap::CameraModelId::kOpenCV)) {
    return InvalidArgumentError("--camera-model is '" + model_name +
                                "'; use SIMPLE_PINHOLE, PINHOLE, SIMPLE_RADIAL, RADIAL or OPENCV");
  }
  const int expected = colmap::CameraModelNumParams(*model);
  if (static_cast<int>(params.size()) != expected) {
    return InvalidArgumentError("--camera-params has " + std::to_string(params.size()) + " values; " +
                                model_name + " takes " + std::to_string(expected) + " (COLMAP's order)");
  }
  colmap::Camera camera;
  camera.model = *model;
  camera.params = params;
  return std::optional<colmap::Camera>(camera);
}

StatusOr<std::unique_ptr<QueryInputs>> QueryInputs::Open(const QueryInputOptions& options) {
  std::unique_ptr<QueryInputs> inputs(new QueryInputs());
  inputs->options_ = options;
  if (!options.queries_path.empty()) {
    CPFLOC_ASSIGN_OR_RETURN(inputs->entries_, colmap::ReadQueryList(options.queries_path));
    for (size_t i = 0; i < inputs->entries_.size(); ++i) inputs->entry_by_name_[inputs->entries_[i].name] = i;
  }
  if (!options.features_path.empty()) {
    std::error_code error;
    if (std::filesystem::is_directory(options.features_path, error)) {
      return InvalidArgumentError("--features '" + options.features_path +
                                  "' is a folder; give a COLMAP database, or pass the images themselves");
    }
    CPFLOC_ASSIGN_OR_RETURN(inputs->database_, QuerySource::Open(options.features_path, options.sift));
  }
  return inputs;
}

const colmap::QueryEntry* QueryInputs::FindEntry(const std::string& input) const {
  auto it = entry_by_name_.find(input);
  if (it == entry_by_name_.end()) it = entry_by_name_.find(std::filesystem::path(input).filename().string());
  return it == entry_by_name_.end() ? nullptr : &entries_[it->second];
}

StatusOr<Query> QueryInputs::Load(const std::string& input) const {
  colmap::QueryEntry entry;
  entry.name = input;
  if (const colmap::QueryEntry* listed = FindEntry(input)) {
    entry.name = database_ != nullptr ? listed->name : input;
    entry.camera = listed->camera;
  }
  if (options_.camera) {
    // The flags' intrinsics, with the list's image size when it has one (checked below).
    colmap::Camera camera = *options_.camera;
    if (entry.camera) {
      camera.width = entry.camera->width;
      camera.height = entry.camera->height;
    }
    entry.camera = camera;
  }
  if (database_ != nullptr) {
    auto query = database_->Load(entry);
    if (!query.ok()) return query.status().WithContext("'" + input + "'");
    return query;
  }
  auto features = ExtractRootSift(input, options_.sift);
  if (!features.ok()) return features.status();
  if (entry.camera && entry.camera->width != 0 &&
      (entry.camera->width != features->image_width || entry.camera->height != features->image_height)) {
    return InvalidArgumentError("image '" + input + "' is " + std::to_string(features->image_width) + "x" +
                                std::to_string(features->image_height) + " but " + options_.queries_path +
                                " says " + std::to_string(entry.camera->width) + "x" +
                                std::to_string(entry.camera->height));
  }
  Query query;
  query.image_width = features->image_width;
  query.image_height = features->image_height;
  query.keypoints_xy = std::move(features->keypoints_xy);
  query.descriptors = std::move(features->descriptors);
  if (entry.camera) {
    query.intrinsics = QueryIntrinsics{static_cast<int>(entry.camera->model), entry.camera->params};
  }
  return query;
}

}  // namespace cpfloc::client
