#include "eval/diagnostics_file.h"

#include <fstream>
#include <nlohmann/json.hpp>

namespace cpfloc::eval {

StatusOr<std::map<std::string, QueryDiagnostics>> ReadDiagnosticsFile(const std::string& path) {
  std::ifstream file(path);
  if (!file) return NotFoundError("cannot open diagnostics file '" + path + "'");
  std::map<std::string, QueryDiagnostics> by_name;
  std::string line;
  size_t line_number = 0;
  while (std::getline(file, line)) {
    ++line_number;
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    auto error = [&](const std::string& message) {
      return InvalidArgumentError(path + ":" + std::to_string(line_number) + ": " + message);
    };
    const nlohmann::json j = nlohmann::json::parse(line, nullptr, /*allow_exceptions=*/false);
    if (j.is_discarded() || !j.is_object()) return error("not a JSON object");
    QueryDiagnostics d;
    d.line = line_number;
    const auto name = j.find("name");
    if (name == j.end() || !name->is_string()) return error("no string field \"name\"");
    d.name = name->get<std::string>();
    if (const auto it = j.find("success"); it != j.end()) {
      if (!it->is_boolean()) return error("\"success\" is not a boolean");
      d.success = it->get<bool>();
    }
    if (const auto it = j.find("num_inliers"); it != j.end()) {
      if (!it->is_number_unsigned()) return error("\"num_inliers\" is not a non-negative integer");
      d.num_inliers = it->get<size_t>();
    }
    if (const auto it = j.find("focal_length"); it != j.end() && it->is_number()) {
      d.focal_length = it->get<double>();
    }
    if (const auto it = j.find("inlier_query_indices"); it != j.end()) {
      if (!it->is_array()) return error("\"inlier_query_indices\" is not an array");
      for (const auto& index : *it) {
        if (!index.is_number_unsigned() || index.get<uint64_t>() > UINT32_MAX) {
          return error("\"inlier_query_indices\" holds " + index.dump() +
                       ", not a keypoint index");
        }
        d.inlier_query_indices.push_back(index.get<uint32_t>());
      }
    }
    if (const auto t = j.find("timings_ms"); t != j.end() && t->is_object()) {
      if (const auto total = t->find("total"); total != t->end() && total->is_number()) {
        d.total_ms = total->get<double>();
      }
    }
    const auto [it, inserted] = by_name.emplace(d.name, d);
    if (!inserted) {
      return error("query '" + d.name + "' appears twice (first on line " +
                   std::to_string(it->second.line) + ")");
    }
  }
  return by_name;
}

}  // namespace cpfloc::eval
