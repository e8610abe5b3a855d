#include "model/inspect.h"

#include <algorithm>
#include <cstdio>
#include <map>

namespace cpfloc {
namespace {

struct GroupSpec {
  const char* name;
  std::vector<std::string> tags;
  const char* unit;
};

std::string FormatFixed(double value, int decimals) {
  char buffer[64];
  std::snprintf(buffer, sizeof(buffer), "%.*f", decimals, value);
  return buffer;
}

std::string PadRight(const std::string& text, size_t width) {
  return text.size() >= width ? text : text + std::string(width - text.size(), ' ');
}
std::string PadLeft(const std::string& text, size_t width) {
  return text.size() >= width ? text : std::string(width - text.size(), ' ') + text;
}

// Renders rows of cells with each column as wide as its widest cell; columns listed in
// `right_aligned` are right-aligned (numbers).
std::string RenderTable(const std::vector<std::vector<std::string>>& rows,
                        const std::vector<bool>& right_aligned) {
  std::vector<size_t> widths;
  for (const auto& row : rows) {
    widths.resize(std::max(widths.size(), row.size()), 0);
    for (size_t c = 0; c < row.size(); ++c) widths[c] = std::max(widths[c], row[c].size());
  }
  std::string out;
  for (const auto& row : rows) {
    std::string line = " ";
    for (size_t c = 0; c < row.size(); ++c) {
      const bool right = c < right_aligned.size() && right_aligned[c];
      line += "  " + (right ? PadLeft(row[c], widths[c]) : PadRight(row[c], widths[c]));
    }
    while (!line.empty() && line.back() == ' ') line.pop_back();
    out += line + "\n";
  }
  return out;
}

std::string PerUnit(double bytes_per_unit, const std::string& unit) {
  if (unit.empty() || bytes_per_unit <= 0) return "";
  return FormatFixed(bytes_per_unit, bytes_per_unit < 100 ? 2 : 1) + " B/" + unit;
}

// The reconstructions the metadata lists; malformed entries are skipped (the metadata is
// provenance, not something the localizer depends on).
std::vector<InspectSourceRow> SourcesFromMetadata(const nlohmann::json& metadata,
                                                  const InspectReport& report) {
  std::vector<InspectSourceRow> rows;
  if (!metadata.is_object()) return rows;
  auto text = [](const nlohmann::json& j, const char* key) {
    const auto it = j.find(key);
    return it != j.end() && it->is_string() ? it->get<std::string>() : std::string();
  };
  auto number = [](const nlohmann::json& j, const char* key, auto fallback) {
    const auto it = j.find(key);
    return it != j.end() && it->is_number() ? it->get<decltype(fallback)>() : fallback;
  };
  const auto sources = metadata.find("sources");
  if (sources != metadata.end() && sources->is_array()) {
    for (const nlohmann::json& source : *sources) {
      if (!source.is_object()) continue;
      InspectSourceRow row;
      row.sparse_dir = text(source, "sparse_dir");
      row.database = text(source, "database");
      row.num_points = number(source, "points", uint64_t{0});
      row.num_images = number(source, "images", uint64_t{0});
      row.num_cameras = number(source, "cameras", uint64_t{0});
      row.first_point = number(source, "first_point", uint64_t{0});
      row.first_image = number(source, "first_image", uint64_t{0});
      row.max_position_error_m = number(source, "max_position_error_m", -1.0);
      const auto offset = source.find("offset");
      if (offset != source.end() && offset->is_array() && offset->size() == 3) {
        for (int k = 0; k < 3; ++k) {
          if ((*offset)[k].is_number()) row.offset[k] = (*offset)[k].get<double>();
        }
      }
      rows.push_back(std::move(row));
    }
    return rows;
  }
  const auto source = metadata.find("source");
  if (source != metadata.end() && source->is_object()) {
    InspectSourceRow row;
    row.sparse_dir = text(*source, "sparse_dir");
    row.database = text(*source, "database");
    row.num_points = report.num_points;
    row.num_images = report.num_images;
    row.num_cameras = report.num_cameras;
    rows.push_back(std::move(row));
  }
  return rows;
}

}  // namespace

std::string FormatBytes(uint64_t bytes) {
  if (bytes < 1024) return std::to_string(bytes) + " B";
  const double kib = bytes / 1024.0;
  if (kib < 1024) return FormatFixed(kib, 1) + " KiB";
  const double mib = kib / 1024.0;
  if (mib < 1024) return FormatFixed(mib, 1) + " MiB";
  return FormatFixed(mib / 1024.0, 2) + " GiB";
}

InspectReport BuildInspectReport(const Model& model) {
  InspectReport report;
  report.path = model.path();
  report.format_version = model.format_version();
  report.file_size = model.file_size();
  report.derived_bytes = model.derived_bytes();
  report.num_points = model.num_points();
  report.num_images = model.num_images();
  report.num_cameras = static_cast<uint32_t>(model.cameras().size());
  report.num_words = model.num_words();
  report.num_coarse = model.vocabulary().num_coarse;
  report.num_entries = model.num_entries();
  report.num_observations = model.num_observations();
  report.signature_bits = model.signature_bits();
  report.image_id_type = model.visibility().point_image_ids32.empty() ? "u16" : "u32";
  report.metadata_json = std::string(model.metadata_json());
  report.sources =
      SourcesFromMetadata(nlohmann::json::parse(report.metadata_json, nullptr, false), report);

  const std::vector<GroupSpec> group_specs = {
      {"vocabulary", {"VCOC", "VCWO", "VWRD"}, "word"},
      {"hamming embedding", {"HPRJ", "HTHR"}, "word"},
      {"inverted file", {"IWOF", "IPID", "ISIG"}, "entry"},
      {"points", {"PXYZ", "PCID"}, "point"},
      {"visibility", {"VPOF", "VIMG", "VINP"}, "observation"},
      {"images", {"IMGR", "IMGN"}, "image"},
      {"image-centre index", {"ICTR", "ISPX"}, "image"},  // version 2; empty in version 1
      {"cameras", {"CAMR", "CAMP"}, "camera"},
      {"params + metadata", {"PARM", "META"}, ""},
  };
  const std::map<std::string, uint64_t> unit_counts = {
      {"word", report.num_words},          {"entry", report.num_entries},
      {"point", report.num_points},        {"observation", report.num_observations},
      {"image", report.num_images},        {"camera", report.num_cameras},
  };
  auto units_of = [&](const std::string& unit) -> uint64_t {
    const auto it = unit_counts.find(unit);
    return it == unit_counts.end() ? 0 : it->second;
  };
  const double file_size = std::max<double>(1.0, static_cast<double>(report.file_size));

  uint64_t section_bytes = 0;
  for (const ModelSectionInfo& section : model.sections()) {
    InspectSectionRow row;
    row.tag = section.tag;
    row.name = section.name;
    row.element_type = section.element_type;
    row.offset = section.offset;
    row.count = section.count;
    row.bytes = section.bytes;
    row.share = section.bytes / file_size;
    for (const GroupSpec& group : group_specs) {
      if (std::find(group.tags.begin(), group.tags.end(), section.tag) != group.tags.end()) {
        row.unit = group.unit;
      }
    }
    const uint64_t units = units_of(row.unit);
    row.bytes_per_unit = units > 0 ? static_cast<double>(row.bytes) / units : 0.0;
    section_bytes += section.bytes;
    report.sections.push_back(std::move(row));
  }
  std::sort(report.sections.begin(), report.sections.end(),
            [](const auto& a, const auto& b) { return a.offset < b.offset; });

  for (const GroupSpec& spec : group_specs) {
    InspectGroupRow group;
    group.name = spec.name;
    group.tags = spec.tags;
    group.unit = spec.unit;
    for (const InspectSectionRow& row : report.sections) {
      if (std::find(spec.tags.begin(), spec.tags.end(), row.tag) != spec.tags.end()) {
        group.bytes += row.bytes;
      }
    }
    group.share = group.bytes / file_size;
    group.units = units_of(group.unit);
    group.bytes_per_unit = group.units > 0 ? static_cast<double>(group.bytes) / group.units : 0.0;
    report.groups.push_back(std::move(group));
  }
  InspectGroupRow overhead;
  overhead.name = "header, table, padding";
  overhead.bytes = report.file_size - std::min(report.file_size, section_bytes);
  overhead.share = overhead.bytes / file_size;
  report.groups.push_back(std::move(overhead));
  return report;
}

std::string RenderInspectText(const InspectReport& report) {
  std::string out;
  out += "model " + report.path + "\n";
  out += "  format version " + std::to_string(report.format_version) + ", " +
         FormatBytes(report.file_size) + " (" + std::to_string(report.file_size) + " bytes)\n";
  const std::vector<std::vector<std::string>> counts = {
      {"points", std::to_string(report.num_points)},
      {"images", std::to_string(report.num_images) + " (image ids stored as " +
                     report.image_id_type + ")"},
      {"cameras", std::to_string(report.num_cameras)},
      {"words", std::to_string(report.num_words) + " in " + std::to_string(report.num_coarse) +
                    " coarse cells"},
      {"entries (point, word)", std::to_string(report.num_entries)},
      {"observations (point, image)", std::to_string(report.num_observations)},
      {"signature bits", std::to_string(report.signature_bits)},
  };
  out += "\n" + RenderTable(counts, {false, false});

  if (!report.sources.empty()) {
    std::vector<std::vector<std::string>> sources = {
        {"reconstruction", "points", "images", "cameras", "offset (m)", "position error", "sparse model"}};
    for (size_t k = 0; k < report.sources.size(); ++k) {
      const InspectSourceRow& row = report.sources[k];
      sources.push_back({std::to_string(k + 1), std::to_string(row.num_points),
                         std::to_string(row.num_images), std::to_string(row.num_cameras),
                         FormatFixed(row.offset[0], 3) + ", " + FormatFixed(row.offset[1], 3) +
                             ", " + FormatFixed(row.offset[2], 3),
                         row.max_position_error_m < 0
                             ? "-"
                             : FormatFixed(1000 * row.max_position_error_m, 4) + " mm",
                         row.sparse_dir});
    }
    out += "\n" + RenderTable(sources, {false, true, true, true, true, true, false});
  }

  std::vector<std::vector<std::string>> groups = {{"part", "bytes", "share", "cost"}};
  for (const InspectGroupRow& group : report.groups) {
    groups.push_back({group.name, FormatBytes(group.bytes), FormatFixed(100 * group.share, 1) + "%",
                      PerUnit(group.bytes_per_unit, group.unit)});
  }
  groups.push_back({"total", FormatBytes(report.file_size), "100.0%", ""});
  out += "\n" + RenderTable(groups, {false, true, true, true});
  if (report.derived_bytes > 0) {
    out += "\n  derived at open, beyond the file: image -> point index " +
           FormatBytes(report.derived_bytes) + " (" +
           FormatFixed(static_cast<double>(report.derived_bytes) /
                           std::max<uint64_t>(1, report.num_observations), 2) +
           " B per observation)\n";
  }

  std::vector<std::vector<std::string>> sections = {
      {"tag", "section", "type", "count", "bytes", "share", "cost"}};
  for (const InspectSectionRow& row : report.sections) {
    sections.push_back({row.tag, row.name, row.element_type, std::to_string(row.count),
                        FormatBytes(row.bytes), FormatFixed(100 * row.share, 1) + "%",
                        PerUnit(row.bytes_per_unit, row.unit)});
  }
  out += "\n" + RenderTable(sections, {false, false, false, true, true, true, true});
  out += "\nmetadata " + report.metadata_json + "\n";
  return out;
}

nlohmann::json RenderInspectJson(const InspectReport& report) {
  nlohmann::json out;
  out["path"] = report.path;
  out["format_version"] = report.format_version;
  out["file_size"] = report.file_size;
  out["derived_bytes"] = report.derived_bytes;
  out["counts"] = {{"points", report.num_points},
                   {"images", report.num_images},
                   {"cameras", report.num_cameras},
                   {"words", report.num_words},
                   {"coarse_cells", report.num_coarse},
                   {"entries", report.num_entries},
                   {"observations", report.num_observations},
                   {"signature_bits", report.signature_bits}};
  out["image_id_type"] = report.image_id_type;
  out["sources"] = nlohmann::json::array();
  for (const InspectSourceRow& row : report.sources) {
    nlohmann::json source = {{"sparse_dir", row.sparse_dir},   {"database", row.database},
                             {"points", row.num_points},       {"images", row.num_images},
                             {"cameras", row.num_cameras},     {"first_point", row.first_point},
                             {"first_image", row.first_image}, {"offset", row.offset}};
    if (row.max_position_error_m >= 0) source["max_position_error_m"] = row.max_position_error_m;
    out["sources"].push_back(std::move(source));
  }
  out["groups"] = nlohmann::json::array();
  for (const InspectGroupRow& group : report.groups) {
    out["groups"].push_back({{"name", group.name},
                             {"tags", group.tags},
                             {"bytes", group.bytes},
                             {"share", group.share},
                             {"unit", group.unit},
                             {"units", group.units},
                             {"bytes_per_unit", group.bytes_per_unit}});
  }
  out["sections"] = nlohmann::json::array();
  for (const InspectSectionRow& row : report.sections) {
    out["sections"].push_back({{"tag", row.tag},
                               {"name", row.name},
                               {"element_type", row.element_type},
                               {"offset", row.offset},
                               {"count", row.count},
                               {"bytes", row.bytes},
                               {"share", row.share},
                               {"unit", row.unit},
                               {"bytes_per_unit", row.bytes_per_unit}});
  }
  // The metadata is a validated JSON object; embed it as such.
  nlohmann::json metadata = nlohmann::json::parse(report.metadata_json, nullptr, false);
  out["metadata"] = metadata.is_discarded() ? nlohmann::json(report.metadata_json) : metadata;
  return out;
}

}  // namespace cpfloc
