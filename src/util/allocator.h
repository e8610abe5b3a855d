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

// Serves blocks up to 32 MB from the heap and trims only when more than `retain_bytes` are free
// at its top. 0 leaves glibc's defaults. InvalidArgument above 1 GB; Internal when mallopt
// refuses (or on a C library without mallopt).
Status RetainFreedMemory(size_t retain_bytes);

}  // namespace cpfloc
