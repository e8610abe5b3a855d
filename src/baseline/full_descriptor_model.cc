#include "baseline/full_descriptor_model.h"

#include <algorithm>
#include <numeric>
#include <unordered_map>

#include "build/map_observations.h"
#include "colmap/database.h"
#include "colmap/reconstruction_io.h"
#include "index/quantizer.h"
#include "model/array_checks.h"
#include "util/descriptor.h"
#include "util/progress.h"

namespace cpfloc {
namespace {

template <typename T>
uint64_t BytesOf(const std::vector<T>& v) {
  return static_cast<uint64_t>(v.size()) * sizeof(T);
}

// A centroid set stored as the compact model stores it: uint8 when every value is a byte.
uint64_t CentroidBytes(const std::vector<float>& centroids) {
  return array_checks::AllBytes(centroids) ? centroids.size() : BytesOf(centroids);
}

}  // namespace

FullDescriptorMemory FullDescriptorModel::Memory() const {
  FullDescriptorMemory m;
  m.vocabulary_bytes =
      CentroidBytes(coarse_centroids) + BytesOf(coarse_word_offsets) + CentroidBytes(word_centroids);
  m.descriptor_bytes = BytesOf(entry_descriptors);
  m.entry_point_id_bytes = BytesOf(entry_point_ids);
  m.word_offset_bytes = BytesOf(word_entry_offsets);
  m.point_bytes = BytesOf(point_offsets_xyz) + sizeof(origin);
  return m;
}

StatusOr<FullDescriptorModel> BuildFullDescriptorModel(const BuildOptions& options,
                                                       const ModelContent& compact) {
  CPFLOC_ASSIGN_OR_RETURN(const colmap::Reconstruction reconstruction,
                          colmap::ReadReconstruction(options.sparse_dir, options.sparse_format));
  if (reconstruction.points3D.size() != compact.point_colmap_ids.size()) {
    return InvalidArgumentError("COLMAP model " + options.sparse_dir + " has " +
                                std::to_string(reconstruction.points3D.size()) +
                                " points but the compact model " +
                                std::to_string(compact.point_colmap_ids.size()) +
                                " (built from another reconstruction?)");
  }
  // Points are in reconstruction order in both representations (build/map_observations.h).
  size_t index = 0;
  for (const auto& [point_id, point] : reconstruction.points3D) {
    if (compact.point_colmap_ids[index++] != point_id) {
      return InvalidArgumentError("point3D " + std::to_string(point_id) + " of " +
                                  options.sparse_dir + " is not in the compact model at index " +
                                  std::to_string(index - 1) + " (built from another reconstruction?)");
    }
  }
  CPFLOC_ASSIGN_OR_RETURN(const auto database,
                          colmap::FeatureDatabase::OpenReadOnly(options.database_path));
  // The same observations, descriptor conversion, vocabulary and assignment as the compact
  // model: only what is stored per entry differs.
  CPFLOC_ASSIGN_OR_RETURN(MapObservations observations,
                          GatherMapObservations(reconstruction, *database, options.sparse_dir));
  ConvertToRootSift(options.descriptor_input, &observations);

  FullDescriptorModel model;
  model.num_words = compact.num_words;
  model.coarse_centroids = compact.coarse_centroids;
  model.coarse_word_offsets = compact.coarse_word_offsets;
  model.word_centroids = compact.word_centroids;
  model.origin = compact.origin;
  model.point_offsets_xyz = compact.point_offsets_xyz;

  QuantizerOptions quantizer_options;
  quantizer_options.coarse_probes = static_cast<uint32_t>(options.build_coarse_probes);
  CPFLOC_ASSIGN_OR_RETURN(const Quantizer quantizer,
                          Quantizer::Create(model.vocabulary(), quantizer_options));
  CPFLOC_ASSIGN_OR_RETURN(const std::vector<uint32_t> words,
                          AssignObservationsToWords(quantizer, observations, options.num_threads));
  PointWordEntries entries = MakePointWordEntries(observations, words, model.num_words);
  model.word_entry_offsets = std::move(entries.word_offsets);
  model.entry_point_ids = std::move(entries.point_ids);
  model.entry_descriptors = std::move(entries.mean_descriptors);
  return model;
}

}  // namespace cpfloc
