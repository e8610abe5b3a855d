// What to serve: a model name, a version label and the model file.
#pragma once

#include <string>

namespace cpfloc::server {

struct ModelSpec {
  std::string name;     // what requests ask for; [A-Za-z0-9_.-]{1,128}
  std::string version;  // label: a repository version folder, or "1" for explicit files
  std::string path;     // the model file (.cpfm)

  bool operator==(const ModelSpec&) const = default;
};

// True when `name` is usable as a model name (also as a health-service name and a metrics label).
bool IsValidModelName(const std::string& name);

}  // namespace cpfloc::server
