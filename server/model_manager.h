// Owns the hosted models: one serving version per name, its state (loading -> ready ->
// unloading), and the swaps. Requests Acquire a reference-counted handle and keep it while they
// run, so
//  - an unload stops new requests at once and waits for the ones in flight, and
//  - a reload opens the new version completely before it replaces the old one; the old version's
//    mapping is released when its last request finishes.
// Thread-safe. Loading happens outside the lock, so requests keep flowing during a (re)load.
#pragma once

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <shared_mutex>
#include <string>
#include <vector>

#include "server/model_loader.h"
#include "server/model_spec.h"
#include "util/status.h"

namespace cpfloc::server {

enum class ModelState { kLoading, kReady, kUnloading, kFailed };
const char* ModelStateName(ModelState state);

struct ModelStatusInfo {
  ModelSpec spec;
  ModelState state = ModelState::kLoading;
  uint64_t file_bytes = 0;
  uint64_t derived_bytes = 0;  // heap memory derived at open (Model::derived_bytes)
  uint32_t num_points = 0, num_images = 0, num_words = 0;
  uint64_t num_entries = 0;
  double load_ms = 0;
  int64_t loaded_unix_ms = 0;
  std::string error;             // last load error
  // A version is being served (Acquire succeeds for it), and the file it was opened from.
  bool serving = false;
  FileIdentity file_identity;
  // Handles held on the serving version: the requests running or queued on it. The server's own
  // lookups (metrics labels, the file watcher) use this struct, not a handle, so as not to count.
  uint64_t requests_in_flight = 0;
};

// How many models a server hosts. Failed loads are listed (state FAILED, with their error) only
// for names the config gives, and only so many: a ModelAdmin call that fails leaves nothing.
struct ModelLimits {
  uint32_t max_models = 64;        // names loading, ready or unloading
  uint32_t max_failed_models = 16;  // FAILED entries kept for config names
};

class ModelManager {
 public:
  using Handle = std::shared_ptr<const LoadedModel>;
  // Called (outside the lock) whenever a model starts or stops being servable.
  using ServingListener = std::function<void(const std::string& name, bool serving)>;

  explicit ModelManager(ModelLoader loader, ModelLimits limits = {})
      : loader_(std::move(loader)), limits_(limits) {}

  void SetServingListener(ServingListener listener);

  // Opens and starts serving `spec`. InvalidArgument for a bad name or version label,
  // AlreadyExists when the name is being served or loaded, ResourceExhausted past max_models.
  Status Load(const ModelSpec& spec);
  // Replaces a served model by a new version (path / version empty: keep the current one; a
  // new path is of `path_origin`). The old version serves until the new one is open; a failed
  // open leaves the old one serving.
  Status Reload(const std::string& name, const std::string& path, const std::string& version,
                ModelOrigin path_origin = ModelOrigin::kConfig);
  // Stops serving `name` and waits up to `drain_timeout` for requests in flight. Returns whether
  // they all finished; NotFound for an unknown name.
  StatusOr<bool> Unload(const std::string& name, std::chrono::milliseconds drain_timeout);
  // Makes the served set equal to `desired`: loads new names, reloads changed paths / versions
  // and files modified since they were opened, unloads names not in `desired`. Keeps going after
  // an error and returns the first one.
  Status Apply(const std::vector<ModelSpec>& desired, std::chrono::milliseconds drain_timeout);

  // The serving version of `name`; NotFound for an unknown name or a version other than the
  // served one (empty `version` = any), Unavailable while the first load is running.
  StatusOr<Handle> Acquire(const std::string& name, const std::string& version = "") const;

  std::vector<ModelStatusInfo> List() const;
  StatusOr<ModelStatusInfo> Get(const std::string& name) const;
  // Models whose last load failed are listed but not counted.
  size_t num_ready() const;

 private:
  struct Entry {
    ModelSpec spec;
    ModelState state = ModelState::kLoading;
    Handle serving;  // null while loading the first version, after a failed load, when unloading
    std::string error;
    bool reloading = false;
  };

  ModelStatusInfo StatusOf(const Entry& entry) const;
  void Notify(const std::string& name, bool serving);
  // Under the lock: records a failed load of `spec` as a FAILED entry when the rules allow it
  // (a config name, fewer than max_failed_models kept), else removes the entry.
  void KeepOrForgetFailure(const ModelSpec& spec, const std::string& error);

  ModelLoader loader_;
  ModelLimits limits_;
  // Shared by the request path (Acquire) and status reads; exclusive for changes.
  mutable std::shared_mutex mutex_;
  // Signalled when a reload ends: a second reload of the same model waits for the first, then
  // reloads again (the file may have changed meanwhile), instead of being refused.
  std::condition_variable_any reload_ended_;
  std::map<std::string, Entry> entries_;
  ServingListener listener_;
};

}  // namespace cpfloc::server
