// The map's observations with their descriptors, and the per-(point, word) integer means built
// from them: the shared first half of `cpfloc build` and of the full-descriptor baseline.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "build/build_options.h"
#include "colmap/database.h"
#include "colmap/reconstruction.h"
#include "index/quantizer.h"
#include "util/status.h"

namespace cpfloc {

// Every track element of every 3D point with its descriptor, ordered by point. Points are
// indexed in reconstruction.points3D order and images in reconstruction.images order, the
// order of the compact model.
struct MapObservations {
  std::vector<uint32_t> point_index;  // per observation
  std::vector<uint32_t> image_index;  // per observation
  std::vector<uint8_t> descriptors;   // per observation x 128
  size_t size() const { return point_index.size(); }
};

// Errors name the file and the record: an empty track, an unknown image, a point2D index beyond
// the image's descriptors.
StatusOr<MapObservations> GatherMapObservations(const colmap::Reconstruction& reconstruction,
                                                const colmap::FeatureDatabase& database,
                                                const std::string& sparse_dir);

// The same, appended to `observations` with the point and image indices shifted by
// `first_point` / `first_image` (one reconstruction of a map made of several). On error
// `observations` may hold a partial reconstruction.
Status AppendMapObservations(const colmap::Reconstruction& reconstruction,
                             const colmap::FeatureDatabase& database, const std::string& sparse_dir,
                             uint32_t first_point, uint32_t first_image,
                             MapObservations* observations);

// RootSIFT is used as is; plain SIFT (given, or detected when `input` is kAuto) is converted in
// place (METHOD.md "descriptors"), for the observations from `first_observation` on. Returns
// "rootsift" or "sift (converted to rootsift)".
std::string ConvertToRootSift(DescriptorInput input, MapObservations* observations,
                              size_t first_observation = 0);

// The word of every observation, on `num_threads` threads.
StatusOr<std::vector<uint32_t>> AssignObservationsToWords(const Quantizer& quantizer,
                                                          const MapObservations& observations,
                                                          int num_threads);

// One entry per (point, word): the rounded integer mean of the point's descriptors in that
// word. Entries are ordered by word, then point.
struct PointWordEntries {
  std::vector<uint32_t> word_offsets;  // num_words + 1
  std::vector<uint32_t> point_ids;
  std::vector<uint32_t> words;         // per entry
  std::vector<uint8_t> mean_descriptors;  // per entry x 128
  size_t size() const { return point_ids.size(); }
};

PointWordEntries MakePointWordEntries(const MapObservations& observations,
                                      const std::vector<uint32_t>& word_of_observation,
                                      uint32_t num_words);

}  // namespace cpfloc
