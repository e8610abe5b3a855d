// `cpfloc build`: turns a COLMAP reconstruction and its feature database into a compact model.
#pragma once

#include <array>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "build/build_options.h"
#include "model/model_content.h"
#include "util/status.h"

namespace cpfloc {

// One reconstruction of the map: where it came from and where it went.
struct BuildSourceReport {
  std::string sparse_dir;     // absolute
  std::string database_path;  // absolute
  uint32_t num_points = 0;
  uint32_t num_images = 0;
  uint32_t num_cameras = 0;
  uint64_t num_observations = 0;  // track elements
  // Its points, images and cameras are [first_*, first_* + num_*) of the model.
  uint32_t first_point = 0;
  uint32_t first_image = 0;
  uint32_t first_camera = 0;
  // Added to its world coordinates (zero for the first reconstruction).
  std::array<double, 3> offset{0, 0, 0};
  // Added to its COLMAP ids (zero for the first): model id = source id + offset.
  uint64_t point_id_offset = 0;
  uint32_t image_id_offset = 0;
  uint32_t camera_id_offset = 0;
  std::string descriptor_kind;
  // The largest distance between a point's stored position (double origin + float offset) and
  // its translated source position: the float offsets lose precision far from the origin.
  double max_position_error_m = 0;
};

struct BuildReport {
  uint32_t num_points = 0;
  uint32_t num_images = 0;
  uint64_t num_observations = 0;
  uint64_t num_entries = 0;
  uint32_t num_words = 0;
  std::string descriptor_kind;  // "rootsift" or "sift (converted)"
  std::string vocabulary_source;  // "trained on N descriptors" or "from MODEL"
  std::vector<BuildSourceReport> sources;  // one per reconstruction, in --sparse order
  double seconds_reading = 0, seconds_vocabulary = 0, seconds_assignment = 0,
         seconds_embedding = 0, seconds_writing = 0, seconds_total = 0;
};

// The report of one reconstruction as JSON: the model's metadata "sources" entries and
// `cpfloc build --json`.
nlohmann::json SourceReportJson(const BuildSourceReport& source);

// Computes the model content from the inputs named in `options` (everything but writing).
StatusOr<ModelContent> BuildModelContent(const BuildOptions& options, BuildReport* report);

// BuildModelContent + WriteModel to options.out_path. On failure no file is left at out_path.
StatusOr<BuildReport> BuildModel(const BuildOptions& options);

}  // namespace cpfloc
