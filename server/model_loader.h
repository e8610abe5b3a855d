// Knows how to open one model version: memory-map and validate the file, then build the
// Localizer that serves it. Knows nothing about versions, states or swaps (model_manager.h).
#pragma once

#include <cstdint>
#include <memory>

#include "model/model.h"
#include "pipeline/localizer.h"
#include "pipeline/localizer_options.h"
#include "server/model_spec.h"
#include "util/status.h"

namespace cpfloc::server {

struct FileIdentity {
  uint64_t device = 0;
  uint64_t inode = 0;
  bool operator==(const FileIdentity&) const = default;
};

// One opened version. Requests hold it through a shared_ptr: the mapping lives until the last
// request using this version has finished.
struct LoadedModel {
  ModelSpec spec;
  std::shared_ptr<const Model> model;
  std::unique_ptr<const Localizer> localizer;
  double load_ms = 0;          // open + validation + localizer setup
  int64_t loaded_unix_ms = 0;  // when it was opened
  int64_t file_mtime_ns = 0;   // the file's modification time at open (SIGHUP reloads changed files)
  FileIdentity file_identity;  // the inode opened (ModelFileWatcher watches it while it is at the path)
};

struct ModelLoaderOptions {
  ModelOpenOptions open;
  // Base options of every localizer; the model-dependent ones (signature bits) come from the file.
  LocalizerOptions localizer;
};

class ModelLoader {
 public:
  explicit ModelLoader(ModelLoaderOptions options) : options_(std::move(options)) {}

  // Errors name the model and the file (NotFound for a missing file, DataLoss / InvalidArgument
  // for a damaged one).
  StatusOr<std::shared_ptr<const LoadedModel>> Load(const ModelSpec& spec) const;

  const ModelLoaderOptions& options() const { return options_; }

 private:
  ModelLoaderOptions options_;
};

// Which file a path names now: device and inode (zeros when it cannot be read).
FileIdentity IdentifyFile(const std::string& path);

// The file's modification time in nanoseconds, 0 when it cannot be read.
int64_t FileModificationTimeNs(const std::string& path);

}  // namespace cpfloc::server
