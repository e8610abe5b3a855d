#include "util/mapped_file.h"

#include <sys/mman.h>

#include <cerrno>
#include <cstring>

namespace cpfloc {

StatusOr<std::unique_ptr<MappedFile>> MappedFile::Open(const std::string& path) {
  CPFLOC_ASSIGN_OR_RETURN(ReadOnlyFile file, ReadOnlyFile::Open(path, path));
  return Map(std::move(file));
}

StatusOr<std::unique_ptr<MappedFile>> MappedFile::Map(ReadOnlyFile file) {
  if (!file.is_regular()) {
    return FailedPreconditionError("'" + file.name() + "' is " + file.kind() + ", not a regular file");
  }
  const size_t size = static_cast<size_t>(file.size());
  if (size == 0) return DataLossError("'" + file.name() + "' is empty");
  void* addr = ::mmap(nullptr, size, PROT_READ, MAP_SHARED, file.fd(), 0);
  if (addr == MAP_FAILED) {
    const int err = errno;
    return FailedPreconditionError("cannot map '" + file.name() + "': " + std::strerror(err));
  }
  return std::unique_ptr<MappedFile>(
      new MappedFile(file.name(), static_cast<const std::byte*>(addr), size));
}

MappedFile::~MappedFile() {
  if (data_ != nullptr) ::munmap(const_cast<std::byte*>(data_), size_);
}

}  // namespace cpfloc
