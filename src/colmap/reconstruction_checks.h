// Internal: the cross-reference checks shared by the text and binary readers, so both formats
// reject the same inconsistencies. Messages here say what is wrong; the reader prefixes where
// (file and line, or file and record).
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <unordered_map>
#include <vector>

#include "colmap/reconstruction.h"
#include "util/status.h"

namespace cpfloc::colmap::internal {

// Built once all cameras and images are read; then checks every point as it is read, and at the
// end that every triangulated point2D belongs to the track of the point it names.
class TrackChecker {
 public:
  explicit TrackChecker(const Reconstruction& reconstruction);

  // nullopt when the point is consistent: non-empty track, known images, point2D indices in
  // range, each such point2D naming this point, no element twice.
  std::optional<std::string> CheckPoint(const Point3D& point);

  struct UncoveredObservation {
    uint32_t image_id = 0;
    uint32_t point2D_idx = 0;
    std::string message;
  };
  // The first point2D (by image, then index) whose point3D_id is set but which no track holds.
  std::optional<UncoveredObservation> FindUncoveredObservation(
      const Reconstruction& reconstruction) const;

 private:
  struct ImageEntry {
    const Image* image;
    std::vector<bool> in_track;  // per point2D: seen in some track
  };
  // The entry of an image id, or null. Dense ids (the usual case) index a table directly: this
  // runs once per observation, millions of times for big models.
  ImageEntry* Find(uint32_t image_id) {
    if (!dense_index_.empty()) {
      if (image_id >= dense_index_.size() || dense_index_[image_id] < 0) return nullptr;
      return &entries_[static_cast<size_t>(dense_index_[image_id])];
    }
    const auto it = sparse_index_.find(image_id);
    return it == sparse_index_.end() ? nullptr : &entries_[it->second];
  }
  std::vector<ImageEntry> entries_;  // in image id order
  std::vector<int32_t> dense_index_;
  std::unordered_map<uint32_t, size_t> sparse_index_;
};

// nullopt when the image's camera exists.
std::optional<std::string> CheckImageCamera(const Reconstruction& reconstruction,
                                            const Image& image);

// What the writers need to produce a readable model: known camera models with the right number
// of params (binary files store no count), image names without line breaks, NUL or surrounding
// spaces.
Status CheckReconstructionWritable(const Reconstruction& reconstruction);

}  // namespace cpfloc::colmap::internal
