// Notices a served model file being written in place (inotify IN_MODIFY on the mapped inode),
// which the documented procedure (write beside, rename over) never does. The mapping then shows
// bytes that were not validated, and a truncation makes the next read of a lost page SIGBUS: no
// user-space check can make that safe, so the watcher refuses the model at once (unload: new
// requests get NOT_FOUND; the requests already running keep reading, which is the remaining
// window), and when the writer closes the file (IN_CLOSE_WRITE) opens it again, validating it
// completely: a valid file is served again, a damaged one is listed FAILED with its error.
// Renames over the path (the safe way) are not in-place writes and are left to SIGHUP / reload.
#pragma once

#include <atomic>
#include <chrono>
#include <map>
#include <string>
#include <thread>

#include "server/model_manager.h"

namespace cpfloc::server {

class ModelFileWatcher {
 public:
  ModelFileWatcher(ModelManager* models, std::chrono::milliseconds drain_timeout);
  ~ModelFileWatcher();  // stops the thread
  ModelFileWatcher(const ModelFileWatcher&) = delete;
  ModelFileWatcher& operator=(const ModelFileWatcher&) = delete;

  // A model became ready: watch its file now rather than at the next second's resync.
  void Poke();

  // Models refused because their file was written in place (since start).
  uint64_t refused() const { return refused_.load(); }

 private:
  void Run();
  void Resync();  // watches the files of the models now ready

  ModelManager* models_;
  std::chrono::milliseconds drain_timeout_;
  int inotify_ = -1;
  int wake_[2] = {-1, -1};
  std::map<int, ModelSpec> watched_;   // watch descriptor -> the model served from that inode
  std::map<int, ModelSpec> refused_specs_;  // watch descriptor -> refused, waiting for close
  std::atomic<uint64_t> refused_{0};
  std::thread thread_;
};

}  // namespace cpfloc::server
