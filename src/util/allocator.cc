#include "util/allocator.h"

#include <algorithm>
#include <string>

#if defined(__GLIBC__)
#include <malloc.h>
#endif

// AddressSanitizer, ThreadSanitizer and MemorySanitizer replace malloc with their own allocator:
// glibc's tuning (mallopt, malloc_trim, mallinfo2) does not apply to the heap then.
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
#define CPFLOC_MALLOC_REPLACED 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(thread_sanitizer) || __has_feature(memory_sanitizer)
#define CPFLOC_MALLOC_REPLACED 1
#endif
#endif
#ifndef CPFLOC_MALLOC_REPLACED
#define CPFLOC_MALLOC_REPLACED 0
#endif

namespace cpfloc {

bool UsesGlibcHeap() {
#if CPFLOC_MALLOC_REPLACED || !defined(__GLIBC__)
  return false;
#else
  return true;
#endif
}

Status RetainFreedMemory(size_t retain_bytes) {
  if (retain_bytes == 0) return Status::Ok();
  constexpr size_t kMaxRetain = size_t{1} << 30;  // mallopt takes an int
  if (retain_bytes > kMaxRetain) {
    return InvalidArgumentError("retained free memory is " + std::to_string(retain_bytes) +
                                " bytes; the limit is " + std::to_string(kMaxRetain));
  }
#if CPFLOC_MALLOC_REPLACED
  // A sanitizer's allocator (ASan's quarantine and reuse, TSan's): glibc's thresholds do not
  // apply, and ASan's mallopt refuses them. Nothing to tune.
  return Status::Ok();
#elif defined(__GLIBC__)
  // 32 MB is the largest mmap threshold glibc accepts on 64-bit systems.
  const int mmap_threshold = static_cast<int>(std::min<size_t>(retain_bytes, size_t{32} << 20));
  if (mallopt(M_MMAP_THRESHOLD, mmap_threshold) != 1 ||
      mallopt(M_TRIM_THRESHOLD, static_cast<int>(retain_bytes)) != 1) {
    return InternalError("mallopt refused the mmap / trim thresholds");
  }
  return Status::Ok();
#else
  return InternalError("RetainFreedMemory needs glibc's mallopt");
#endif
}

Status LimitHeapArenas(size_t arenas) {
  if (arenas == 0) return Status::Ok();
  constexpr size_t kMaxArenas = 1024;
  if (arenas > kMaxArenas) {
    return InvalidArgumentError("heap arenas is " + std::to_string(arenas) + "; the limit is " +
                                std::to_string(kMaxArenas));
  }
#if CPFLOC_MALLOC_REPLACED
  return Status::Ok();  // a sanitizer's allocator, not glibc's (see RetainFreedMemory)
#elif defined(__GLIBC__)
  if (mallopt(M_ARENA_MAX, static_cast<int>(arenas)) != 1) return InternalError("mallopt refused M_ARENA_MAX");
  return Status::Ok();
#else
  return InternalError("LimitHeapArenas needs glibc's mallopt");
#endif
}

bool ReleaseFreedMemory() {
#if CPFLOC_MALLOC_REPLACED
  return false;
#elif defined(__GLIBC__)
  return malloc_trim(0) == 1;
#else
  return false;
#endif
}

HeapUsage CurrentHeapUsage() {
  HeapUsage usage;
#if CPFLOC_MALLOC_REPLACED
  return usage;  // a sanitizer's allocator, not glibc's: mallinfo2 would describe an unused heap
#elif defined(__GLIBC__) && (__GLIBC__ > 2 || (__GLIBC__ == 2 && __GLIBC_MINOR__ >= 33))
  const struct mallinfo2 info = mallinfo2();
  usage.available = true;
  usage.in_use_bytes = info.uordblks + info.hblkhd;
  usage.retained_bytes = info.fordblks;
  return usage;
#else
  return usage;
#endif
}

}  // namespace cpfloc
