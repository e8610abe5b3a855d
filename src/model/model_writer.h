// Writes a ModelContent as a compact model file (model/format.h).
#pragma once

#include <string>

#include "model/model_content.h"
#include "util/status.h"

namespace cpfloc {

// Validates the content (ValidateModelContent), writes it to `path + ".tmp-<pid>"` in the same
// directory, fsyncs and renames it over `path`, so a reader never sees a partial model. On any
// failure the temporary file is removed and `path` is left as it was. Point image ids are stored
// as uint16 when the model has at most 65,535 images, point COLMAP ids as uint32 when they fit.
Status WriteModel(const ModelContent& content, const std::string& path);

}  // namespace cpfloc
