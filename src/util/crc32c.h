// CRC-32C (Castagnoli) with the SSE4.2 instruction; the checksum of model sections.
#pragma once

#include <cstddef>
#include <cstdint>

namespace cpfloc {

// Extends `crc` (start with 0) over `size` bytes.
uint32_t Crc32c(const void* data, size_t size, uint32_t crc = 0);

}  // namespace cpfloc
