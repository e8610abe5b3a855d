// Knows how to open one model version: open the file once (inside the allowed roots when the
// path came from a ModelAdmin call), check through that descriptor that it is a regular file
// that fits the mapped-bytes budget, memory-map and validate it, then build the Localizer that
// serves it. Knows nothing about versions, states or swaps (model_manager.h).
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>

#include "model/model.h"
#include "pipeline/localizer.h"
#include "pipeline/localizer_options.h"
#include "server/mapped_bytes_budget.h"
#include "server/model_roots.h"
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
// Set once its LoadedModel is destroyed completely, mapping and budget share given back. The
// last handle's weak_ptr expires before the destructor runs (on the thread that dropped it), so
// an unload that waited only for that could report "drained" while the file was still mapped.
class ReleasedFlag {
 public:
  ReleasedFlag() = default;
  ReleasedFlag(const ReleasedFlag&) = delete;
  ReleasedFlag& operator=(const ReleasedFlag&) = delete;
  ~ReleasedFlag() { released_->store(true, std::memory_order_release); }
  std::shared_ptr<const std::atomic<bool>> flag() const { return released_; }

 private:
  std::shared_ptr<std::atomic<bool>> released_ = std::make_shared<std::atomic<bool>>(false);
};

struct LoadedModel {
  ReleasedFlag released;  // first member: destroyed last
  ModelSpec spec;
  // Its share of limits.max_mapped_bytes, given back after the mapping (declared before it).
  std::unique_ptr<MappedBytesBudget::Reservation> mapped_bytes;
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
  // Where ModelAdmin paths may point (ModelOrigin::kAdmin specs); none by default.
  ModelRoots admin_roots;
  // Null: no limit.
  std::shared_ptr<MappedBytesBudget> budget;
};

class ModelLoader {
 public:
  explicit ModelLoader(ModelLoaderOptions options) : options_(std::move(options)) {}

  // Errors name the model and the file by its name only, never by its host path (they reach
  // clients): NotFound for a missing file, PermissionDenied for a ModelAdmin path outside the
  // roots, FailedPrecondition for a directory / FIFO / device, ResourceExhausted past the
  // mapped-bytes budget, DataLoss / InvalidArgument for a damaged file.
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
