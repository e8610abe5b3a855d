// A read-only memory mapping of a whole file, unmapped on destruction.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <span>
#include <string>

#include "util/read_only_file.h"
#include "util/status.h"

namespace cpfloc {

class MappedFile {
 public:
  // Opens `path` (never blocking on a FIFO or a device) and maps it; messages name the path.
  static StatusOr<std::unique_ptr<MappedFile>> Open(const std::string& path);
  // Maps the file behind an open descriptor, after checking through that descriptor that it is
  // a non-empty regular file; path() is the file's name(). The descriptor is closed (the
  // mapping keeps the file alive).
  static StatusOr<std::unique_ptr<MappedFile>> Map(ReadOnlyFile file);
  ~MappedFile();
  MappedFile(const MappedFile&) = delete;
  MappedFile& operator=(const MappedFile&) = delete;

  std::span<const std::byte> bytes() const { return {data_, size_}; }
  const std::byte* data() const { return data_; }
  size_t size() const { return size_; }
  // The path, or the label the file was opened under.
  const std::string& path() const { return path_; }

 private:
  MappedFile(std::string path, const std::byte* data, size_t size)
      : path_(std::move(path)), data_(data), size_(size) {}
  std::string path_;
  const std::byte* data_;
  size_t size_;
};

}  // namespace cpfloc
