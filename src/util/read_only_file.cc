#include "util/read_only_file.h"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <climits>
#include <cstring>
#include <utility>

namespace cpfloc {

StatusOr<ReadOnlyFile> ReadOnlyFile::Open(const std::string& path, const std::string& name,
                                          ReadOnlyFileOptions options) {
  int flags = O_RDONLY | O_CLOEXEC | O_NONBLOCK;
  if (!options.follow_symlinks) flags |= O_NOFOLLOW;
  const int fd = ::open(path.c_str(), flags);
  if (fd < 0) {
    const int err = errno;
    const std::string message = "cannot open '" + name + "': " + std::strerror(err);
    if (err == ENOENT || err == ENOTDIR) return NotFoundError(message);
    if (err == EACCES || err == EPERM || err == ELOOP) return PermissionDeniedError(message);
    return FailedPreconditionError(message);
  }
  struct stat st {};
  if (::fstat(fd, &st) != 0) {
    const int err = errno;
    ::close(fd);
    return FailedPreconditionError("cannot stat '" + name + "': " + std::strerror(err));
  }
  return ReadOnlyFile(fd, st, name);
}

ReadOnlyFile::ReadOnlyFile(ReadOnlyFile&& other) noexcept
    : fd_(std::exchange(other.fd_, -1)), stat_(other.stat_), name_(std::move(other.name_)) {}

ReadOnlyFile& ReadOnlyFile::operator=(ReadOnlyFile&& other) noexcept {
  if (this != &other) {
    if (fd_ >= 0) ::close(fd_);
    fd_ = std::exchange(other.fd_, -1);
    stat_ = other.stat_;
    name_ = std::move(other.name_);
  }
  return *this;
}

ReadOnlyFile::~ReadOnlyFile() {
  if (fd_ >= 0) ::close(fd_);
}

int64_t ReadOnlyFile::modification_time_ns() const {
  return static_cast<int64_t>(stat_.st_mtim.tv_sec) * 1000000000 + stat_.st_mtim.tv_nsec;
}

const char* ReadOnlyFile::kind() const {
  const mode_t mode = stat_.st_mode;
  if (S_ISREG(mode)) return "a regular file";
  if (S_ISDIR(mode)) return "a directory";
  if (S_ISFIFO(mode)) return "a FIFO";
  if (S_ISCHR(mode)) return "a character device";
  if (S_ISBLK(mode)) return "a block device";
  if (S_ISSOCK(mode)) return "a socket";
  return "not a regular file";
}

std::string ReadOnlyFile::OpenedPath() const {
  char link[PATH_MAX + 1];
  const std::string proc = "/proc/self/fd/" + std::to_string(fd_);
  const ssize_t n = ::readlink(proc.c_str(), link, PATH_MAX);
  if (n <= 0) return "";
  return std::string(link, static_cast<size_t>(n));
}

}  // namespace cpfloc
