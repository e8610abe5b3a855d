#include "colmap/query_list.h"

#include <unordered_map>

#include "colmap/reconstruction_io.h"
#include "colmap/text_io.h"

namespace cpfloc::colmap {

using internal::FieldReader;

StatusOr<std::vector<QueryEntry>> ReadQueryList(const std::string& path) {
  CPFLOC_ASSIGN_OR_RETURN(const internal::FileContents contents,
                          internal::FileContents::Read(path));
  std::vector<QueryEntry> queries;
  std::unordered_map<std::string, size_t> first_line_of;
  internal::LineCursor lines(contents.view());
  std::string_view line;
  while (lines.Next(&line)) {
    if (internal::IsBlankOrComment(line)) continue;
    FieldReader fields(path, lines.line_number(), line);
    QueryEntry entry;
    std::string_view name;
    if (!fields.Token("NAME", &name)) return fields.status();
    entry.name = std::string(name);
    if (fields.tokens().CountRemaining() > 0) {
      Camera camera;
      std::string_view model_name;
      if (!fields.Token("MODEL", &model_name)) return fields.status();
      // The model before the size: on a garbage line the second token is what is wrong, and
      // "WIDTH 'x' is not an integer" would point at the wrong field.
      auto model = CameraModelFromName(std::string(model_name));
      if (!model.ok()) return fields.Error(model.status().message());
      if (!fields.Integer("WIDTH", &camera.width) || !fields.Integer("HEIGHT", &camera.height)) {
        return fields.status();
      }
      if (camera.width == 0 || camera.height == 0) {
        return fields.Error("query '" + entry.name + "': image size " +
                            std::to_string(camera.width) + "x" + std::to_string(camera.height) +
                            "; width and height must be >= 1");
      }
      camera.model = *model;
      const size_t expected = static_cast<size_t>(CameraModelNumParams(camera.model));
      const size_t found = fields.tokens().CountRemaining();
      if (found != expected) {
        return fields.Error("query '" + entry.name + "': model " + std::string(model_name) +
                            " has " + std::to_string(expected) + " params, the line has " +
                            std::to_string(found));
      }
      camera.params.resize(expected);
      for (double& param : camera.params) {
        if (!fields.Double("PARAMS[]", &param)) return fields.status();
      }
      entry.camera = std::move(camera);
    }
    const auto [it, inserted] = first_line_of.emplace(entry.name, lines.line_number());
    if (!inserted) {
      return fields.Error("duplicate query '" + entry.name + "' (first on line " +
                          std::to_string(it->second) + ")");
    }
    queries.push_back(std::move(entry));
  }
  return queries;
}

Status WriteQueryList(const std::vector<QueryEntry>& queries, const std::string& path) {
  internal::BufferedFileWriter file(path);
  CPFLOC_RETURN_IF_ERROR(file.Open());
  std::string& out = file.buffer();
  for (const QueryEntry& entry : queries) {
    if (entry.name.empty() || entry.name.find_first_of(" \t\r\n") != std::string::npos) {
      return InvalidArgumentError("query list '" + path + "': name " + internal::Quote(entry.name) +
                                  " is empty or holds whitespace");
    }
    out += entry.name;
    if (entry.camera.has_value()) {
      const Camera& camera = *entry.camera;
      const int expected = CameraModelNumParams(camera.model);
      if (expected < 0 || camera.params.size() != static_cast<size_t>(expected)) {
        return InvalidArgumentError("query list '" + path + "': query '" + entry.name +
                                    "': model " + CameraModelName(camera.model) + " needs " +
                                    std::to_string(expected) + " params, the camera has " +
                                    std::to_string(camera.params.size()));
      }
      out += ' ';
      out += CameraModelName(camera.model);
      out += ' ';
      internal::AppendInteger(&out, camera.width);
      out += ' ';
      internal::AppendInteger(&out, camera.height);
      for (const double param : camera.params) {
        out += ' ';
        internal::AppendDouble(&out, param);
      }
    }
    out += '\n';
  }
  return file.Close();
}

}  // namespace cpfloc::colmap
