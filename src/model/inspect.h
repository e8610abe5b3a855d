// What a model file holds and where its bytes go: `cpfloc inspect` prints this.
#pragma once

#include <nlohmann/json.hpp>

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "model/model.h"

namespace cpfloc {

struct InspectSectionRow {
  std::string tag;
  std::string name;
  std::string element_type;
  uint64_t offset = 0;
  uint64_t count = 0;
  uint64_t bytes = 0;
  double share = 0;            // of the file size
  std::string unit;            // "entry", "point", "observation", ... (that of its group)
  double bytes_per_unit = 0;   // 0 when the model has no such unit
};

// A part of the model (several sections), e.g. the inverted file = offsets + point ids +
// signatures, so its cost per entry includes the offsets.
struct InspectGroupRow {
  std::string name;
  std::vector<std::string> tags;
  uint64_t bytes = 0;
  double share = 0;
  std::string unit;
  uint64_t units = 0;
  double bytes_per_unit = 0;
};

// One reconstruction of the map, from the build metadata ("sources"; a model built before
// maps could hold several gives its one "source" with the model's counts).
struct InspectSourceRow {
  std::string sparse_dir;
  std::string database;
  uint64_t num_points = 0;
  uint64_t num_images = 0;
  uint64_t num_cameras = 0;
  uint64_t first_point = 0;
  uint64_t first_image = 0;
  std::array<double, 3> offset{0, 0, 0};  // added to its world coordinates
  double max_position_error_m = -1;       // -1: not recorded
};

struct InspectReport {
  std::string path;
  uint32_t format_version = 0;
  uint64_t file_size = 0;
  uint64_t derived_bytes = 0;  // heap memory derived at open (Model::derived_bytes)
  uint32_t num_points = 0;
  uint32_t num_images = 0;
  uint32_t num_cameras = 0;
  uint32_t num_words = 0;
  uint32_t num_coarse = 0;
  uint64_t num_entries = 0;
  uint64_t num_observations = 0;
  uint32_t signature_bits = 0;
  std::string image_id_type;   // "u16" or "u32"
  std::vector<InspectSectionRow> sections;  // in file order
  std::vector<InspectGroupRow> groups;      // the last one is header, table and padding
  std::vector<InspectSourceRow> sources;    // empty when the metadata names none
  std::string metadata_json;
};

InspectReport BuildInspectReport(const Model& model);

// Aligned table with KiB / MiB sizes.
std::string RenderInspectText(const InspectReport& report);
nlohmann::json RenderInspectJson(const InspectReport& report);

// "512 B", "12.3 KiB", "104.6 MiB", "1.20 GiB".
std::string FormatBytes(uint64_t bytes);

}  // namespace cpfloc
