// What to serve: a model name, a version label and the model file; and the checks of the
// strings a client may send (names, versions, request ids).
#pragma once

#include <string>

#include "util/status.h"

namespace cpfloc::server {

// Where a spec's path came from. Paths of ModelAdmin calls must resolve inside
// admin.allowed_roots, checked at every open (model_roots.h); the config's are the operator's.
enum class ModelOrigin { kConfig, kAdmin };

struct ModelSpec {
  std::string name;     // what requests ask for; [A-Za-z0-9_.-]{1,128}
  std::string version;  // label: a repository version folder, or "1" for explicit files
  std::string path;     // the model file (.cpfm)
  ModelOrigin origin = ModelOrigin::kConfig;

  bool operator==(const ModelSpec&) const = default;
};

// True when `name` is usable as a model name (also as a health-service name and a metrics label).
bool IsValidModelName(const std::string& name);
// Version labels follow the same rule: [A-Za-z0-9_.-], 1-128 characters.
bool IsValidVersionLabel(const std::string& version);

// InvalidArgument naming `field` and echoing the value (cut to 128 characters and escaped)
// when it is not a valid model name / version label.
Status CheckModelName(const std::string& field, const std::string& name);
Status CheckVersionLabel(const std::string& field, const std::string& version);
// A request id is optional; when given, at most 128 visible ASCII characters (no spaces or
// control characters: it is echoed in the response and in the log line).
Status CheckRequestId(const std::string& request_id);

}  // namespace cpfloc::server
