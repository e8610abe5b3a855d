#include "server/model_file_watcher.h"

#include "server/model_loader.h"

#include <fcntl.h>
#include <poll.h>
#include <spdlog/spdlog.h>
#include <sys/inotify.h>
#include <unistd.h>

#include <set>

namespace cpfloc::server {

ModelFileWatcher::ModelFileWatcher(ModelManager* models, std::chrono::milliseconds drain_timeout)
    : models_(models), drain_timeout_(drain_timeout) {
  inotify_ = inotify_init1(IN_NONBLOCK | IN_CLOEXEC);
  if (inotify_ < 0 || pipe2(wake_, O_CLOEXEC | O_NONBLOCK) != 0) {
    spdlog::warn("model files: inotify unavailable; in-place writes of served models are not detected");
    return;
  }
  thread_ = std::thread([this] { Run(); });
}

ModelFileWatcher::~ModelFileWatcher() {
  if (thread_.joinable()) {
    const char byte = 1;
    (void)!write(wake_[1], &byte, 1);
    thread_.join();
  }
  for (int fd : {inotify_, wake_[0], wake_[1]}) {
    if (fd >= 0) close(fd);
  }
}

void ModelFileWatcher::Resync() {
  std::set<int> current;
  for (const ModelStatusInfo& info : models_->List()) {
    if (info.state != ModelState::kReady) continue;
    // Only while the path still names the inode that was opened: after a rename over it, the
    // mapped file is no longer at the path (SIGHUP / ReloadModel take the new one).
    if (!info.serving || IdentifyFile(info.spec.path) != info.file_identity) continue;
    // The same inode keeps its watch descriptor; a file renamed over the path gets a new one.
    const int wd = inotify_add_watch(inotify_, info.spec.path.c_str(), IN_MODIFY | IN_CLOSE_WRITE);
    if (wd < 0) continue;
    watched_[wd] = info.spec;
    current.insert(wd);
  }
  for (auto it = watched_.begin(); it != watched_.end();) {
    if (current.count(it->first) == 0 && refused_specs_.count(it->first) == 0) {
      inotify_rm_watch(inotify_, it->first);
      it = watched_.erase(it);
    } else {
      ++it;
    }
  }
}

void ModelFileWatcher::Poke() {
  const char byte = 0;
  if (wake_[1] >= 0) (void)!write(wake_[1], &byte, 1);
}

void ModelFileWatcher::Run() {
  alignas(inotify_event) char buffer[8192];
  for (;;) {
    Resync();
    pollfd fds[2] = {{wake_[0], POLLIN, 0}, {inotify_, POLLIN, 0}};
    if (poll(fds, 2, 1000) < 0) continue;
    if (fds[0].revents != 0) {
      char bytes[64];
      const ssize_t n = read(wake_[0], bytes, sizeof(bytes));
      bool stop = false;
      for (ssize_t i = 0; i < n; ++i) stop = stop || bytes[i] == 1;
      if (stop) return;
      continue;  // a poke: a model became ready, watch it now
    }
    if ((fds[1].revents & POLLIN) == 0) continue;
    const ssize_t n = read(inotify_, buffer, sizeof(buffer));
    for (ssize_t offset = 0; n > 0 && offset < n;) {
      const auto* event = reinterpret_cast<const inotify_event*>(buffer + offset);
      offset += static_cast<ssize_t>(sizeof(inotify_event) + event->len);
      const auto spec = watched_.find(event->wd);
      if (spec == watched_.end()) continue;
      if ((event->mask & IN_MODIFY) != 0 && refused_specs_.count(event->wd) == 0) {
        // Status, not a handle: the unload below waits for every holder of the version.
        const auto served = models_->Get(spec->second.name);
        const bool serving_this_file = served.ok() && served->serving && served->spec.path == spec->second.path;
        if (!serving_this_file) continue;
        spdlog::error("model {}: its file {} is being written in place while mapped; refusing the model until "
                      "the writer closes it (replace model files with a rename, docs/SERVER.md)",
                      spec->second.name, spec->second.path);
        refused_specs_[event->wd] = spec->second;
        ++refused_;
        (void)models_->Unload(spec->second.name, drain_timeout_);
      }
      if ((event->mask & IN_CLOSE_WRITE) != 0) {
        const auto refused = refused_specs_.find(event->wd);
        if (refused == refused_specs_.end()) continue;
        const ModelSpec again = refused->second;
        refused_specs_.erase(refused);
        const Status loaded = models_->Load(again);  // validates the whole file again
        if (loaded.ok()) {
          spdlog::info("model {}: {} was closed by its writer and validates; serving it again", again.name, again.path);
        } else {
          spdlog::error("model {}: {} after the in-place write: {}", again.name, again.path, loaded.ToString());
        }
      }
    }
  }
}

}  // namespace cpfloc::server
