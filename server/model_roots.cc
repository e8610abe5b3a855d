#include "server/model_roots.h"

#include <limits.h>
#include <stdlib.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <memory>

#include "util/untrusted_text.h"

namespace cpfloc::server {
namespace fs = std::filesystem;
namespace {

// realpath(3); empty with errno set when it fails.
std::string RealPath(const std::string& path) {
  std::unique_ptr<char, decltype(&free)> resolved(::realpath(path.c_str(), nullptr), &free);
  return resolved ? std::string(resolved.get()) : std::string();
}

Status Outside(const std::string& requested) {
  return PermissionDeniedError("path '" + EchoUntrusted(requested) +
                               "' is not inside the folders open to ModelAdmin "
                               "(admin.allowed_roots / --admin-allowed-root)");
}

}  // namespace

StatusOr<ModelRoots> ModelRoots::Resolve(const std::vector<std::string>& roots) {
  ModelRoots resolved;
  for (const std::string& root : roots) {
    std::error_code error;
    const std::string real = RealPath(root);
    if (real.empty() || !fs::is_directory(real, error)) {
      return NotFoundError("admin.allowed_roots: '" + root + "' is not a directory");
    }
    resolved.roots_.push_back(real);
    std::string configured = fs::path(root).lexically_normal().string();
    if (configured.size() > 1 && configured.back() == '/') configured.pop_back();
    resolved.configured_.push_back(configured);
  }
  return resolved;
}

bool ModelRoots::Contains(const std::string& path) const { return Below(roots_, path); }

bool ModelRoots::Below(const std::vector<std::string>& roots, const std::string& path) {
  for (const std::string& root : roots) {
    if (root == "/") return true;
    if (path.size() >= root.size() && path.compare(0, root.size(), root) == 0 &&
        (path.size() == root.size() || path[root.size()] == '/')) {
      return true;
    }
  }
  return false;
}

StatusOr<ReadOnlyFile> ModelRoots::OpenInside(const std::string& requested,
                                              const std::string& name) const {
  if (requested.empty()) return InvalidArgumentError("path is empty; name a model file");
  if (requested.find('\0') != std::string::npos || requested.size() >= PATH_MAX) {
    return InvalidArgumentError("path '" + EchoUntrusted(requested) + "' (" +
                                std::to_string(requested.size()) +
                                " bytes) must be shorter than " + std::to_string(PATH_MAX) +
                                " bytes and hold no NUL byte");
  }
  if (requested.front() != '/') {
    return InvalidArgumentError("path '" + EchoUntrusted(requested) +
                                "' must be absolute (the server's working directory is not "
                                "the caller's)");
  }
  if (roots_.empty()) {
    return PermissionDeniedError(
        "no folder is open to ModelAdmin paths: set admin.allowed_roots (--admin-allowed-root) "
        "or a model repository");
  }
  // Lexically first: a path that does not even name a place inside is refused without
  // touching the file system.
  // (A root may be configured through a symlink, /srv/models -> /data/models: either spelling.)
  const fs::path lexical = fs::path(requested).lexically_normal();
  if (!Below(configured_, lexical.string()) && !Contains(lexical.string())) return Outside(requested);
  const std::string resolved = RealPath(requested);
  if (resolved.empty()) {
    if (errno != ENOENT) return Outside(requested);
    // Missing: say so only when the deepest folder that exists resolves inside (through a
    // symlink in a root it may lead anywhere, and existence there is nobody's business).
    for (fs::path parent = lexical.parent_path(); !parent.empty() && parent != parent.root_path();
         parent = parent.parent_path()) {
      const std::string real_parent = RealPath(parent.string());
      if (real_parent.empty()) {
        if (errno == ENOENT) continue;
        return Outside(requested);
      }
      if (!Contains(real_parent)) return Outside(requested);
      return NotFoundError("no model file '" + EchoUntrusted(requested) +
                           "' (its folder is inside the allowed roots)");
    }
    return Outside(requested);
  }
  if (!Contains(resolved)) return Outside(requested);  // e.g. a symlink out of the root
  // O_NOFOLLOW: a symlink swapped in after realpath fails (ELOOP) instead of being followed.
  CPFLOC_ASSIGN_OR_RETURN(ReadOnlyFile file,
                          ReadOnlyFile::Open(resolved, name, {.follow_symlinks = false}));
  const std::string opened = file.OpenedPath();
  if (!opened.empty() && !Contains(opened)) return Outside(requested);
  return file;
}

}  // namespace cpfloc::server
