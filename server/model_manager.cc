#include "server/model_manager.h"

#include <spdlog/spdlog.h>

#include <set>
#include <thread>

namespace cpfloc::server {

const char* ModelStateName(ModelState state) {
  switch (state) {
    case ModelState::kLoading: return "loading";
    case ModelState::kReady: return "ready";
    case ModelState::kUnloading: return "unloading";
    case ModelState::kFailed: return "failed";
  }
  return "unknown";
}

void ModelManager::SetServingListener(ServingListener listener) {
  std::lock_guard lock(mutex_);
  listener_ = std::move(listener);
}

void ModelManager::Notify(const std::string& name, bool serving) {
  ServingListener listener;
  {
    std::lock_guard lock(mutex_);
    listener = listener_;
  }
  if (listener) listener(name, serving);
}

void ModelManager::KeepOrForgetFailure(const ModelSpec& spec, const std::string& error) {
  size_t failed = 0;
  for (const auto& [name, entry] : entries_) {
    failed += name != spec.name && entry.state == ModelState::kFailed ? 1 : 0;
  }
  if (spec.origin == ModelOrigin::kConfig && failed < limits_.max_failed_models) {
    Entry& entry = entries_[spec.name];
    entry = Entry{};
    entry.spec = spec;
    entry.state = ModelState::kFailed;
    entry.error = error;
    return;
  }
  if (spec.origin == ModelOrigin::kConfig) {
    spdlog::warn("model {}: not listed as failed: {} failed models are listed already "
                 "(limits.max_failed_models)", spec.name, failed);
  }
  entries_.erase(spec.name);
}

Status ModelManager::Load(const ModelSpec& spec) {
  CPFLOC_RETURN_IF_ERROR(CheckModelName("model name", spec.name));
  CPFLOC_RETURN_IF_ERROR(CheckVersionLabel("version", spec.version));
  {
    std::lock_guard lock(mutex_);
    auto it = entries_.find(spec.name);
    if (it != entries_.end() && it->second.state != ModelState::kFailed) {
      return Status(StatusCode::kAlreadyExists,
                    "model '" + spec.name + "' is already " + ModelStateName(it->second.state) +
                        "; use ReloadModel to replace it");
    }
    size_t hosted = 0;
    for (const auto& [name, entry] : entries_) hosted += entry.state != ModelState::kFailed ? 1 : 0;
    if (hosted >= limits_.max_models) {
      const Status refused = ResourceExhaustedError(
          "model '" + spec.name + "': " + std::to_string(hosted) +
          " models are hosted; the limit (limits.max_models) is " +
          std::to_string(limits_.max_models) + "; unload one first");
      spdlog::error("{}", refused.message());
      KeepOrForgetFailure(spec, refused.ToString());
      return refused;
    }
    Entry& entry = entries_[spec.name];
    entry = Entry{};
    entry.spec = spec;
    entry.state = ModelState::kLoading;
  }
  spdlog::info("model {} version {}: loading {}", spec.name, spec.version, spec.path);
  auto loaded = loader_.Load(spec);
  {
    std::lock_guard lock(mutex_);
    auto it = entries_.find(spec.name);
    if (it == entries_.end()) return CancelledError("model '" + spec.name + "' was unloaded while loading");
    Entry& entry = it->second;
    if (!loaded.ok()) {
      spdlog::error("model {}: load failed: {}", spec.name, loaded.status().ToString());
      KeepOrForgetFailure(spec, loaded.status().ToString());
      return loaded.status();
    }
    entry.serving = *loaded;
    entry.state = ModelState::kReady;
    entry.error.clear();
    spdlog::info("model {} version {}: ready ({} points, {} images, {} bytes mapped, {} bytes derived, "
                 "{:.1f} ms)",
                 spec.name, spec.version, (*loaded)->model->num_points(),
                 (*loaded)->model->num_images(), (*loaded)->model->file_size(),
                 (*loaded)->model->derived_bytes(), (*loaded)->load_ms);
  }
  Notify(spec.name, true);
  return Status::Ok();
}

Status ModelManager::Reload(const std::string& name, const std::string& path,
                            const std::string& version, ModelOrigin path_origin) {
  if (!version.empty()) CPFLOC_RETURN_IF_ERROR(CheckVersionLabel("version", version));
  ModelSpec spec;
  {
    std::unique_lock lock(mutex_);
    // A reload already running (an admin call racing a SIGHUP, say) is waited for, not refused.
    reload_ended_.wait(lock, [&] {
      auto it = entries_.find(name);
      return it == entries_.end() || !it->second.reloading;
    });
    auto it = entries_.find(name);
    if (it == entries_.end()) return NotFoundError("model '" + name + "' is not loaded");
    Entry& entry = it->second;
    if (entry.state != ModelState::kReady && entry.state != ModelState::kFailed) {
      return FailedPreconditionError("model '" + name + "' is " + ModelStateName(entry.state) +
                                     "; only a ready or failed model can be reloaded");
    }
    entry.reloading = true;
    spec = entry.spec;
  }
  if (!path.empty()) {
    spec.path = path;
    spec.origin = path_origin;
  }
  if (!version.empty()) spec.version = version;
  spdlog::info("model {}: reloading version {} from {}", name, spec.version, spec.path);
  // The new version is opened completely before the swap; the old one keeps serving meanwhile.
  auto loaded = loader_.Load(spec);
  Handle old_version;
  bool serving_now = false;
  {
    std::lock_guard lock(mutex_);
    // Every path out of this block ends the reload; waiters re-check under the lock.
    reload_ended_.notify_all();
    auto it = entries_.find(name);
    if (it == entries_.end()) return CancelledError("model '" + name + "' was unloaded while reloading");
    Entry& entry = it->second;
    entry.reloading = false;
    if (!loaded.ok()) {
      entry.error = loaded.status().ToString();
      spdlog::error("model {}: reload failed, keeping version {}: {}", name, entry.spec.version,
                    entry.error);
      return loaded.status();
    }
    old_version = std::move(entry.serving);
    serving_now = old_version == nullptr;
    entry.serving = *loaded;
    entry.spec = spec;
    entry.state = ModelState::kReady;
    entry.error.clear();
  }
  spdlog::info("model {}: now serving version {} ({:.1f} ms); the old version is released when "
               "its {} request(s) in flight finish",
               name, spec.version, (*loaded)->load_ms,
               old_version ? old_version.use_count() - 1 : 0);
  // Dropping our reference: the last request in flight on the old version releases its mapping.
  old_version.reset();
  if (serving_now) Notify(name, true);
  return Status::Ok();
}

StatusOr<bool> ModelManager::Unload(const std::string& name,
                                    std::chrono::milliseconds drain_timeout) {
  std::shared_ptr<const std::atomic<bool>> released;
  {
    std::lock_guard lock(mutex_);
    auto it = entries_.find(name);
    if (it == entries_.end()) return NotFoundError("model '" + name + "' is not loaded");
    Entry& entry = it->second;
    if (entry.state == ModelState::kUnloading) {
      return FailedPreconditionError("model '" + name + "' is already unloading");
    }
    if (entry.serving) released = entry.serving->released.flag();
    entry.serving.reset();  // new requests get NotFound from here on
    entry.state = ModelState::kUnloading;
  }
  Notify(name, false);
  spdlog::info("model {}: unloading", name);
  const auto deadline = std::chrono::steady_clock::now() + drain_timeout;
  // Until the version is destroyed, not only unreferenced: its mapping and its share of
  // max_mapped_bytes are given back before Unload returns (a load right after can use them).
  auto done = [&] { return released == nullptr || released->load(std::memory_order_acquire); };
  while (!done() && std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  const bool drained = done();
  {
    std::lock_guard lock(mutex_);
    auto it = entries_.find(name);
    if (it != entries_.end() && it->second.state == ModelState::kUnloading) entries_.erase(it);
  }
  if (drained) spdlog::info("model {}: unloaded", name);
  else spdlog::warn("model {}: unloaded with requests still in flight after {} ms", name, drain_timeout.count());
  return drained;
}

Status ModelManager::Apply(const std::vector<ModelSpec>& desired,
                           std::chrono::milliseconds drain_timeout) {
  Status first_error;
  auto keep = [&](const Status& status) {
    if (!status.ok() && first_error.ok()) first_error = status;
  };
  std::set<std::string> wanted;
  for (const ModelSpec& spec : desired) {
    wanted.insert(spec.name);
    std::optional<Entry> current;
    {
      std::lock_guard lock(mutex_);
      auto it = entries_.find(spec.name);
      if (it != entries_.end()) current = it->second;
    }
    if (!current || current->state == ModelState::kFailed) {
      if (current) {
        std::lock_guard lock(mutex_);
        entries_.erase(spec.name);
      }
      keep(Load(spec));
      continue;
    }
    const bool changed = current->spec != spec ||
                         (current->serving &&
                          current->serving->file_mtime_ns != FileModificationTimeNs(spec.path));
    if (changed && current->state == ModelState::kReady) keep(Reload(spec.name, spec.path, spec.version));
  }
  std::vector<std::string> to_unload;
  {
    std::lock_guard lock(mutex_);
    for (const auto& [name, entry] : entries_) {
      if (!wanted.count(name) && entry.state != ModelState::kUnloading) to_unload.push_back(name);
    }
  }
  for (const std::string& name : to_unload) {
    auto drained = Unload(name, drain_timeout);
    if (!drained.ok()) keep(drained.status());
  }
  return first_error;
}

StatusOr<ModelManager::Handle> ModelManager::Acquire(const std::string& name,
                                                     const std::string& version) const {
  std::shared_lock lock(mutex_);
  auto it = entries_.find(name);
  if (it == entries_.end() || it->second.state == ModelState::kUnloading) {
    return NotFoundError("model '" + name + "' is not served (see ListModels)");
  }
  const Entry& entry = it->second;
  if (!entry.serving) {
    if (entry.state == ModelState::kLoading) {
      return UnavailableError("model '" + name + "' is still loading");
    }
    // Known to the server but unusable until an operator fixes and reloads it.
    return FailedPreconditionError("model '" + name + "' failed to load: " + entry.error);
  }
  if (!version.empty() && version != entry.serving->spec.version) {
    return NotFoundError("model '" + name + "' has no version '" + version + "'; serving version '" +
                         entry.serving->spec.version + "'");
  }
  return entry.serving;
}

ModelStatusInfo ModelManager::StatusOf(const Entry& entry) const {
  ModelStatusInfo info;
  info.spec = entry.spec;
  info.state = entry.state;
  info.error = entry.error;
  if (entry.serving) {
    const Model& model = *entry.serving->model;
    info.spec = entry.serving->spec;
    info.file_bytes = model.file_size();
    info.derived_bytes = model.derived_bytes();
    info.num_points = model.num_points();
    info.num_images = model.num_images();
    info.num_words = model.num_words();
    info.num_entries = model.num_entries();
    info.load_ms = entry.serving->load_ms;
    info.loaded_unix_ms = entry.serving->loaded_unix_ms;
    info.serving = entry.state != ModelState::kUnloading;
    info.file_identity = entry.serving->file_identity;
    // Our own reference is one of the owners.
    info.requests_in_flight = static_cast<uint64_t>(entry.serving.use_count() - 1);
  }
  return info;
}

std::vector<ModelStatusInfo> ModelManager::List() const {
  std::shared_lock lock(mutex_);
  std::vector<ModelStatusInfo> out;
  for (const auto& [name, entry] : entries_) out.push_back(StatusOf(entry));
  return out;
}

StatusOr<ModelStatusInfo> ModelManager::Get(const std::string& name) const {
  std::shared_lock lock(mutex_);
  auto it = entries_.find(name);
  if (it == entries_.end()) return NotFoundError("model '" + name + "' is not known to the server");
  return StatusOf(it->second);
}

size_t ModelManager::num_ready() const {
  std::shared_lock lock(mutex_);
  size_t n = 0;
  for (const auto& [name, entry] : entries_) n += entry.state == ModelState::kReady ? 1 : 0;
  return n;
}

}  // namespace cpfloc::server
