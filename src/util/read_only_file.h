// A file opened for reading once, by descriptor, with what fstat says about that descriptor.
// Checks on it (kind, size) and the mapping that follows (util/mapped_file.h) are about the
// same file whatever happens to its path meanwhile: no check-then-open race.
#pragma once

#include <sys/stat.h>

#include <cstdint>
#include <string>

#include "util/status.h"

namespace cpfloc {

struct ReadOnlyFileOptions {
  // false: refuse a path whose last component is a symbolic link (O_NOFOLLOW). After realpath
  // there is none, so one found at open means the path was changed in between.
  bool follow_symlinks = true;
};

class ReadOnlyFile {
 public:
  // open(2) with O_RDONLY | O_CLOEXEC | O_NONBLOCK (a FIFO or a device never blocks the
  // caller; a FIFO opens at once without a writer and is then refused by its kind), plus
  // O_NOFOLLOW unless symlinks are followed; then fstat(2). `name` stands for the file in
  // messages (the path, or a label that does not reveal it). NotFound when missing,
  // PermissionDenied when this process may not read it or a refused symlink is in the way,
  // FailedPrecondition for other errors.
  static StatusOr<ReadOnlyFile> Open(const std::string& path, const std::string& name,
                                     ReadOnlyFileOptions options = {});

  ReadOnlyFile(ReadOnlyFile&& other) noexcept;
  ReadOnlyFile& operator=(ReadOnlyFile&& other) noexcept;
  ReadOnlyFile(const ReadOnlyFile&) = delete;
  ReadOnlyFile& operator=(const ReadOnlyFile&) = delete;
  ~ReadOnlyFile();

  int fd() const { return fd_; }
  const std::string& name() const { return name_; }
  bool is_regular() const { return S_ISREG(stat_.st_mode); }
  uint64_t size() const { return static_cast<uint64_t>(stat_.st_size); }
  // The opened inode (the same file at the path has the same pair).
  uint64_t device() const { return static_cast<uint64_t>(stat_.st_dev); }
  uint64_t inode() const { return static_cast<uint64_t>(stat_.st_ino); }
  int64_t modification_time_ns() const;
  // "a regular file", "a directory", "a FIFO", "a character device", "a block device",
  // "a socket" (for messages).
  const char* kind() const;
  // Where the kernel says the descriptor points (readlink of /proc/self/fd/N): the file that
  // was really opened, whatever the path went through. Empty when /proc is not mounted.
  std::string OpenedPath() const;

 private:
  ReadOnlyFile(int fd, const struct stat& st, std::string name)
      : fd_(fd), stat_(st), name_(std::move(name)) {}
  int fd_ = -1;
  struct stat stat_ {};
  std::string name_;
};

}  // namespace cpfloc
