// Keeps freed memory in the process for reuse instead of returning it to the kernel at once.
//
// glibc serves blocks above 128 KB with their own mmap and trims the heap top above 128 KB, so
// a ~1 MB request buffer is mapped, page-faulted in and unmapped again on every call. On this
// machine (a VM) that added ~2.2 ms to each castle Localize round trip and cost 31 % of the
// 2-worker throughput (docs/BENCHMARKS.md, "Server").
#pragma once

#include <cstddef>

#include "util/status.h"

namespace cpfloc {

// False when glibc's malloc does not serve the heap: another C library, or a sanitizer that
// replaces malloc (AddressSanitizer, ThreadSanitizer, MemorySanitizer). The functions below are
// no-ops then, and CurrentHeapUsage is not available.
bool UsesGlibcHeap();

// Serves blocks up to 32 MB from the heap and trims only when more than `retain_bytes` are free
// at its top. 0 leaves glibc's defaults. InvalidArgument above 1 GB; Internal when mallopt
// refuses (or on a C library without mallopt).
Status RetainFreedMemory(size_t retain_bytes);

// Caps glibc's arenas (M_ARENA_MAX; 0 leaves its default of 8 per core). Each arena keeps its
// own freed memory, and ReleaseFreedMemory cannot return the top of an arena other than the
// main one (glibc's malloc_trim only trims the main heap's top; the tops of the others shrink
// only past M_TRIM_THRESHOLD at a free). Call it before starting threads: arenas already made
// stay. Internal when mallopt refuses (or without glibc); a no-op under a sanitizer's allocator.
Status LimitHeapArenas(size_t arenas);

// Returns the freed memory of every arena to the kernel (glibc's malloc_trim(0): the main
// heap's top is shrunk, free chunks of every arena are given back page by page). The chunks stay
// free for malloc (mallinfo2 still counts them as retained); touching them again page-faults.
// False when nothing was returned or without glibc.
bool ReleaseFreedMemory();

// The C library heap as mallinfo2 sees it (all arenas): bytes handed out to the program
// (`in_use`: a leak grows this) versus bytes freed but kept by the allocator (`retained`: the
// RetainFreedMemory policy grows this). `available` is false without glibc's mallinfo2 or when
// a sanitizer replaces malloc (its heap is not glibc's); the counts are 0 then.
struct HeapUsage {
  bool available = false;
  size_t in_use_bytes = 0;    // uordblks + hblkhd: allocated from arenas and by mmap
  size_t retained_bytes = 0;  // fordblks: free chunks still mapped in the arenas
};
HeapUsage CurrentHeapUsage();

}  // namespace cpfloc
