// A compact model opened read-only through a memory mapping (format: model/format.h).
//
// Open validates the whole file once: header, section table, every section's bounds, type and
// size, every offsets array and id, the strings and the metadata. After that, the typed views
// (model/views.h) are used on the request path without further checks. Nothing big is copied
// or decoded: the views point into the mapping, which lives as long as the Model.
#pragma once

#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "model/image_centre_index.h"
#include "model/image_point_index.h"
#include "model/model_content.h"
#include "model/views.h"
#include "util/mapped_file.h"
#include "util/status.h"

namespace cpfloc {

struct ModelOpenOptions {
  // Verify every section's CRC-32C. On by default: structural validation catches anything that
  // could make the request path read out of bounds, but not a flipped bit in a signature, a
  // centroid or a point, which would silently degrade localization. A server opens a model once
  // per version and the checksum pass costs a few tens of milliseconds at Dubrovnik scale
  // (about as much as paging the file in, which serving needs anyway). Turn it off for quick
  // looks at trusted files (inspection, tests, repeated reopening).
  bool verify_checksums = true;
  // Derive the image -> point index (model/image_point_index.h) when the model has an
  // image-centre index, i.e. can take pose priors: the prior's step-2 slack reads it. About 2 B
  // of memory per observation and two passes over the visibility graph at open (55 ms, 18 MiB
  // at Dubrovnik scale); off for tools that never localize with a prior.
  bool build_image_point_index = true;
};

// One section as stored, for inspection.
struct ModelSectionInfo {
  std::string tag;           // fourcc, e.g. "IPID"
  std::string name;          // the ModelContent field, e.g. "entry_point_ids"
  std::string element_type;  // "u32", "f32", "record", ...
  uint32_t element_size = 0;
  uint64_t offset = 0;
  uint64_t bytes = 0;
  uint64_t count = 0;  // elements
  uint32_t crc = 0;
};

class Model {
 public:
  static StatusOr<std::shared_ptr<const Model>> Open(const std::string& path,
                                                     const ModelOpenOptions& options = {});
  // The same validation on a file already mapped (opened once by descriptor, e.g. by a server
  // that checked where the file lives): messages name file->path().
  static StatusOr<std::shared_ptr<const Model>> Open(std::unique_ptr<MappedFile> file,
                                                     const ModelOpenOptions& options = {});

  Model(const Model&) = delete;
  Model& operator=(const Model&) = delete;

  const VocabularyView& vocabulary() const { return vocabulary_; }
  const HammingEmbeddingView& hamming_embedding() const { return hamming_embedding_; }
  const InvertedFileView& inverted_file() const { return inverted_file_; }
  const VisibilityView& visibility() const { return visibility_; }
  const PointsView& points() const { return points_; }
  // The spatial index of the image centres (format version 2); empty for a version-1 file.
  const ImageCentreIndexView& image_centre_index() const { return image_centre_index_; }
  // The points each image sees, derived at open (ModelOpenOptions::build_image_point_index);
  // empty without an image-centre index or when not asked for. Not part of the file.
  const ImagePointIndex& image_point_index() const { return image_point_index_; }

  uint32_t num_points() const { return points_.num_points; }
  uint32_t num_images() const { return visibility_.num_images; }
  uint32_t num_words() const { return vocabulary_.num_words; }
  uint64_t num_entries() const { return inverted_file_.entry_point_ids.size(); }
  uint64_t num_observations() const { return num_observations_; }
  uint32_t signature_bits() const { return hamming_embedding_.signature_bits; }
  uint64_t projection_seed() const { return projection_seed_; }

  // `index` < num_images(); the name points into the mapping.
  std::string_view image_name(uint32_t index) const;
  ModelImageInfo image_info(uint32_t index) const;
  // `point` < num_points(): provenance for tools (stored as uint32 when every id fits).
  uint64_t point_colmap_id(uint32_t point) const;
  const std::vector<ModelCameraInfo>& cameras() const { return cameras_; }
  std::string_view metadata_json() const { return metadata_json_; }

  uint32_t format_version() const { return format_version_; }
  uint64_t file_size() const { return file_->size(); }
  // Heap memory derived at open, beyond the mapping (the image -> point index).
  uint64_t derived_bytes() const { return image_point_index_.bytes(); }
  const std::string& path() const { return file_->path(); }
  const std::vector<ModelSectionInfo>& sections() const { return sections_; }

 private:
  Model() = default;
  friend class ModelLoader;

  std::unique_ptr<MappedFile> file_;
  uint32_t format_version_ = 0;
  uint64_t num_observations_ = 0;
  uint64_t projection_seed_ = 0;
  VocabularyView vocabulary_;
  HammingEmbeddingView hamming_embedding_;
  InvertedFileView inverted_file_;
  VisibilityView visibility_;
  PointsView points_;
  ImageCentreIndexView image_centre_index_;
  ImagePointIndex image_point_index_;
  std::span<const std::byte> image_records_;  // num_images x ImageRecord
  std::string_view image_names_;
  std::span<const uint32_t> point_colmap_ids32_;
  std::span<const uint64_t> point_colmap_ids64_;
  std::vector<ModelCameraInfo> cameras_;
  std::string_view metadata_json_;
  std::vector<ModelSectionInfo> sections_;
};

// Copies a loaded model back into plain arrays (round-trip tests; reusing the vocabulary and
// embedding of another model). Image ids come back as uint32.
StatusOr<ModelContent> ReadModelContent(const Model& model);

}  // namespace cpfloc
