#include "colmap/reconstruction_checks.h"

#include "colmap/reconstruction_io.h"
#include "colmap/text_io.h"

namespace cpfloc::colmap::internal {

TrackChecker::TrackChecker(const Reconstruction& reconstruction) {
  entries_.reserve(reconstruction.images.size());
  for (const auto& [image_id, image] : reconstruction.images) {
    entries_.push_back(ImageEntry{&image, std::vector<bool>(image.points2D.size(), false)});
  }
  const uint64_t max_id = reconstruction.images.empty() ? 0 : reconstruction.images.rbegin()->first;
  if (max_id < 4 * static_cast<uint64_t>(entries_.size()) + 1024) {
    dense_index_.assign(max_id + 1, -1);
    for (size_t i = 0; i < entries_.size(); ++i)
      dense_index_[entries_[i].image->image_id] = static_cast<int32_t>(i);
  } else {
    for (size_t i = 0; i < entries_.size(); ++i)
      sparse_index_.emplace(entries_[i].image->image_id, i);
  }
}

std::optional<std::string> TrackChecker::CheckPoint(const Point3D& point) {
  // Messages are built only on failure: this runs for every observation of 1.89 M-point models.
  const auto what = [&] { return "point3D " + std::to_string(point.point3D_id); };
  if (point.track.empty())
    return what() + " has an empty track (every point needs >= 1 observation)";
  for (size_t k = 0; k < point.track.size(); ++k) {
    const TrackElement& element = point.track[k];
    const auto where = [&] {
      return what() + " track element " + std::to_string(k) + " (image " +
             std::to_string(element.image_id) + ", point2D " + std::to_string(element.point2D_idx) +
             ")";
    };
    ImageEntry* found = Find(element.image_id);
    if (found == nullptr) return where() + ": unknown image id " + std::to_string(element.image_id);
    ImageEntry& entry = *found;
    if (element.point2D_idx >= entry.in_track.size()) {
      return where() + ": point2D index " + std::to_string(element.point2D_idx) +
             " out of range (image '" + entry.image->name + "' has " +
             std::to_string(entry.in_track.size()) + " points2D)";
    }
    const int64_t named = entry.image->points2D[element.point2D_idx].point3D_id;
    if (named != static_cast<int64_t>(point.point3D_id)) {
      return where() + ": that point2D names point3D " + std::to_string(named) + ", not " +
             std::to_string(point.point3D_id);
    }
    if (entry.in_track[element.point2D_idx]) return where() + ": appears twice in tracks";
    entry.in_track[element.point2D_idx] = true;
  }
  return std::nullopt;
}

std::optional<TrackChecker::UncoveredObservation> TrackChecker::FindUncoveredObservation(
    const Reconstruction& reconstruction) const {
  size_t entry_index = 0;
  for (const auto& [image_id, image] : reconstruction.images) {
    const ImageEntry& entry = entries_[entry_index++];
    for (size_t idx = 0; idx < image.points2D.size(); ++idx) {
      const int64_t point3D_id = image.points2D[idx].point3D_id;
      if (point3D_id < 0 || entry.in_track[idx]) continue;
      UncoveredObservation result;
      result.image_id = image_id;
      result.point2D_idx = static_cast<uint32_t>(idx);
      const bool exists = reconstruction.points3D.count(static_cast<uint64_t>(point3D_id)) > 0;
      result.message = "image " + std::to_string(image_id) + " ('" + image.name + "') point2D " +
                       std::to_string(idx) + " names point3D " + std::to_string(point3D_id) +
                       (exists ? ", whose track does not contain it" : ", which does not exist");
      return result;
    }
  }
  return std::nullopt;
}

std::optional<std::string> CheckImageCamera(const Reconstruction& reconstruction,
                                            const Image& image) {
  if (reconstruction.cameras.count(image.camera_id) > 0) return std::nullopt;
  return "image " + std::to_string(image.image_id) + " ('" + image.name +
         "') names unknown camera id " + std::to_string(image.camera_id) + " (" +
         std::to_string(reconstruction.cameras.size()) + " cameras read)";
}

Status CheckReconstructionWritable(const Reconstruction& reconstruction) {
  for (const auto& [camera_id, camera] : reconstruction.cameras) {
    const int expected = CameraModelNumParams(camera.model);
    if (expected < 0) {
      return InvalidArgumentError("camera " + std::to_string(camera_id) + " has unknown model id " +
                                  std::to_string(static_cast<int>(camera.model)));
    }
    if (camera.params.size() != static_cast<size_t>(expected)) {
      return InvalidArgumentError("camera " + std::to_string(camera_id) + ": model " +
                                  CameraModelName(camera.model) + " has " +
                                  std::to_string(expected) + " params, the camera holds " +
                                  std::to_string(camera.params.size()));
    }
  }
  for (const auto& [image_id, image] : reconstruction.images) {
    if (image.name.empty() || image.name.find_first_of("\n\r") != std::string::npos ||
        image.name.find('\0') != std::string::npos ||
        internal::Trim(image.name).size() != image.name.size()) {
      return InvalidArgumentError("image " + std::to_string(image_id) + " has name " +
                                  Quote(image.name) +
                                  ", which is empty or has line breaks, NUL or surrounding spaces");
    }
  }
  return Status::Ok();
}

}  // namespace cpfloc::colmap::internal
