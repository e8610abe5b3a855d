// The compact model as plain in-memory arrays: what `cpfloc build` computes and the model writer
// serialises. The loaded (memory-mapped) model exposes the same arrays as spans (model/views.h).
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace cpfloc {

struct ModelImageInfo {
  std::string name;
  uint32_t colmap_image_id = 0;
  uint32_t camera_index = 0;       // index into ModelContent::cameras
  uint32_t num_points_seen = 0;    // |P^d| of METHOD.md step 5
  // cam_from_world of the database image (qw qx qy qz, tx ty tz); metadata for tools, not used
  // by the localizer itself.
  std::array<double, 4> cam_from_world_rotation{1, 0, 0, 0};
  std::array<double, 3> cam_from_world_translation{0, 0, 0};
};

struct ModelCameraInfo {
  uint32_t colmap_camera_id = 0;
  int32_t model_id = 0;  // colmap::CameraModelId
  uint32_t width = 0;
  uint32_t height = 0;
  std::vector<double> params;
};

struct ModelContent {
  static constexpr int kDescriptorDim = 128;

  // --- Vocabulary: two-level hierarchical k-means. Words are numbered so that the fine words of
  // coarse cell c are [coarse_word_offsets[c], coarse_word_offsets[c+1]).
  uint32_t num_words = 0;
  std::vector<float> coarse_centroids;        // num_coarse x 128
  std::vector<uint32_t> coarse_word_offsets;  // num_coarse + 1
  std::vector<float> word_centroids;          // num_words x 128

  // --- Hamming embedding (METHOD.md "Hamming Embedding").
  uint32_t signature_bits = 64;    // B: 64 or 128
  uint64_t projection_seed = 0;    // seed of the random orthogonal matrix
  std::vector<float> projection;   // B x 128, row-major (first B rows of an orthogonal matrix)
  std::vector<float> thresholds;   // num_words x B: per-word per-bit medians

  // --- Inverted file: one entry per (3D point, word), grouped by word.
  std::vector<uint32_t> word_entry_offsets;  // num_words + 1
  std::vector<uint32_t> entry_point_ids;     // num_entries
  std::vector<uint64_t> entry_signatures;    // num_entries * (B / 64)

  // --- 3D points: position = origin + offset (float offsets keep 12 bytes per point while the
  // origin keeps georeferenced coordinates exact to the double).
  std::array<double, 3> origin{0, 0, 0};
  std::vector<float> point_offsets_xyz;  // num_points x 3
  std::vector<uint64_t> point_colmap_ids;  // num_points: provenance for tools (not request path)

  // --- Visibility graph, point -> database images (CSR). The image -> point direction is not
  // stored: the pipeline needs only |P^d| (ModelImageInfo::num_points_seen).
  std::vector<uint32_t> point_image_offsets;  // num_points + 1
  std::vector<uint32_t> point_image_ids;      // num_observations; image indices < images.size()

  std::vector<ModelImageInfo> images;
  std::vector<ModelCameraInfo> cameras;

  // Build options and provenance (source paths, counts, tool version) as a JSON object.
  std::string metadata_json = "{}";

  uint32_t num_points() const { return static_cast<uint32_t>(point_offsets_xyz.size() / 3); }
  uint64_t num_entries() const { return entry_point_ids.size(); }
  uint64_t num_observations() const { return point_image_ids.size(); }
  uint32_t num_coarse() const {
    return coarse_word_offsets.empty() ? 0 : static_cast<uint32_t>(coarse_word_offsets.size() - 1);
  }
};

}  // namespace cpfloc
