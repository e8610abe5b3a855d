// Writes a ModelContent as a compact model file (model/format.h).
#pragma once

#include <string>
#include <vector>

#include "model/format.h"
#include "model/model_content.h"
#include "util/status.h"

namespace cpfloc {

// Validates the content (ValidateModelContent), writes it to `path + ".tmp-<pid>"` in the same
// directory, fsyncs and renames it over `path`, so a reader never sees a partial model. On any
// failure the temporary file is removed and `path` is left as it was. Point image ids are stored
// as uint16 when the model has at most 65,535 images, point COLMAP ids as uint32 when they fit.
// Before writing, removes the temporary files of earlier writers that died (RemoveStale...).
// Format version 2 adds the image-centre index (model/image_centre_index.h), derived from the
// images' poses here; version 3 stores centroid sets that are all bytes as uint8. An older
// `format_version` writes that version's layout (compatibility tests, tools for older readers).
struct WriteModelOptions {
  uint32_t format_version = model_format::kFormatVersion;
};
Status WriteModel(const ModelContent& content, const std::string& path,
                  const WriteModelOptions& options = {});

// A writer killed mid-write (Ctrl-C, SIGTERM, SIGKILL, a crash, power loss) leaves
// `path.tmp-<pid>` behind. Removes every such file of `path` whose pid names no running process
// (kill(pid, 0) fails with ESRCH); files of running writers, of other models and names whose
// suffix is not a pid are kept. Best effort: a file that cannot be removed is left. Returns the
// removed paths. Assumes the directory is written from one host (pids of another host mean
// nothing here).
std::vector<std::string> RemoveStaleModelTempFiles(const std::string& path);

}  // namespace cpfloc
