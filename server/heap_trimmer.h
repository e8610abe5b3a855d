// Bounds the freed memory the C library keeps, off the request path: every `interval` a thread
// returns the heap's free pages to the kernel (util/allocator.h ReleaseFreedMemory) once more
// than `min_retained_bytes` of them are kept. Between two
// trims freed request buffers stay mapped for reuse (retain_freed_memory_mb), so a call does not
// page-fault its ~1 MB buffers in again; after a trim the next calls of each thread do, once.
// Without it glibc keeps every freed page it ever had: the soak's RSS grew 24-32 % in 30
// minutes with the heap in use flat (docs/RELIABILITY.md, "Soak").
#pragma once

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <mutex>
#include <thread>

namespace cpfloc::server {

// Arenas for a server of `workers` pipeline threads: one per eight workers. malloc_trim returns
// the top of the main arena only, so with one arena a trim returns everything; a shared arena's
// lock is taken a few times per request (small blocks come from per-thread caches).
size_t HeapArenasForWorkers(size_t workers);

// The freed bytes the heap may keep before the server's trimmer returns them: the retention
// budget (retain_freed_memory_mb), at least 1 MB. Trimming below the budget gives back buffers
// the next requests fault in again (the soak's RSS then swings ~20 MB with the trim cycle).
size_t TrimAboveBytes(uint32_t retain_freed_memory_mb);

class HeapTrimmer {
 public:
  // Trims every `interval` (> 0) while the heap retains at least `min_retained_bytes`.
  explicit HeapTrimmer(std::chrono::milliseconds interval, size_t min_retained_bytes = size_t{1} << 20);
  ~HeapTrimmer();
  HeapTrimmer(const HeapTrimmer&) = delete;
  HeapTrimmer& operator=(const HeapTrimmer&) = delete;

  uint64_t trims() const { return trims_.load(); }
  // The resident set's drop across the trims (a trim that raced allocations counts 0).
  uint64_t released_bytes() const { return released_bytes_.load(); }

 private:
  void Run();

  const std::chrono::milliseconds interval_;
  const size_t min_retained_bytes_;
  std::atomic<uint64_t> trims_{0};
  std::atomic<uint64_t> released_bytes_{0};
  std::mutex mutex_;
  std::condition_variable wake_;
  bool stop_ = false;
  std::thread thread_;
};

}  // namespace cpfloc::server
