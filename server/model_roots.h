// The folders from which ModelAdmin calls may open model files (admin.allowed_roots; default:
// the model repository). A path is opened only when it resolves inside one of them, and the
// answer for a path outside is the same whether or not it exists.
#pragma once

#include <string>
#include <vector>

#include "util/read_only_file.h"
#include "util/status.h"

namespace cpfloc::server {

class ModelRoots {
 public:
  ModelRoots() = default;  // no roots: every ModelAdmin path is refused
  // Each root resolved with realpath; NotFound naming the root when it is missing or not a
  // directory.
  static StatusOr<ModelRoots> Resolve(const std::vector<std::string>& roots);

  // Opens a client-given path: absolute, inside a root lexically and after realpath (so a
  // symlink out of a root is refused), opened with O_NOFOLLOW | O_NONBLOCK | O_CLOEXEC, and the
  // descriptor's own path (/proc/self/fd) inside a root too, which closes the window between
  // the check and the open. `name` labels the file in messages. PermissionDenied -- one message,
  // which says neither whether the file exists nor what it is -- for anything outside;
  // NotFound for a missing file whose folder is inside; InvalidArgument for a relative or
  // malformed path. The caller checks the descriptor's kind and size (fstat).
  StatusOr<ReadOnlyFile> OpenInside(const std::string& requested, const std::string& name) const;

  // Whether an absolute, normalized path is one of the (resolved) roots or below one.
  bool Contains(const std::string& path) const;
  const std::vector<std::string>& roots() const { return roots_; }

 private:
  static bool Below(const std::vector<std::string>& roots, const std::string& path);
  std::vector<std::string> roots_;       // resolved (realpath)
  std::vector<std::string> configured_;  // as configured, normalized: the lexical first check
};

}  // namespace cpfloc::server
