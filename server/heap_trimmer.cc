#include "server/heap_trimmer.h"

#include <algorithm>

#include "server/server_metrics.h"
#include "util/allocator.h"

namespace cpfloc::server {

size_t HeapArenasForWorkers(size_t workers) { return 1 + workers / 8; }

size_t TrimAboveBytes(uint32_t retain_freed_memory_mb) {
  return std::max(size_t{1} << 20, static_cast<size_t>(retain_freed_memory_mb) << 20);
}

HeapTrimmer::HeapTrimmer(std::chrono::milliseconds interval, size_t min_retained_bytes)
    : interval_(interval), min_retained_bytes_(min_retained_bytes) {
  // Without glibc's heap (AddressSanitizer, another C library) there is nothing to trim.
  if (interval_.count() > 0 && CurrentHeapUsage().available) thread_ = std::thread([this] { Run(); });
}

HeapTrimmer::~HeapTrimmer() {
  {
    std::lock_guard lock(mutex_);
    stop_ = true;
  }
  wake_.notify_all();
  if (thread_.joinable()) thread_.join();
}

void HeapTrimmer::Run() {
  std::unique_lock lock(mutex_);
  while (!wake_.wait_for(lock, interval_, [this] { return stop_; })) {
    if (CurrentHeapUsage().retained_bytes < min_retained_bytes_) continue;
    const uint64_t before = ResidentSetBytes();
    ReleaseFreedMemory();
    const uint64_t after = ResidentSetBytes();
    if (before > after) released_bytes_ += before - after;
    ++trims_;
  }
}

}  // namespace cpfloc::server
