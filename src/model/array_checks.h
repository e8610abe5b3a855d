// Whole-array scans used to validate a model once, at load or before writing. Written as plain
// reductions without early exits so the compiler vectorises them (a mapped Dubrovnik-scale model
// is scanned in a few milliseconds); the slower "where is it" searches run only after a scan has
// found a problem, to build the message.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>

namespace cpfloc::array_checks {

// 0 for an empty array.
uint32_t MaxValue(std::span<const uint32_t> values);
uint16_t MaxValue(std::span<const uint16_t> values);
uint64_t MaxValue(std::span<const uint64_t> values);

// Index of the first element >= limit, or values.size().
size_t FirstAtLeast(std::span<const uint32_t> values, uint64_t limit);
size_t FirstAtLeast(std::span<const uint16_t> values, uint64_t limit);

// Index i of the first values[i + 1] < values[i], or values.size() when non-decreasing.
size_t FirstDecrease(std::span<const uint32_t> values);

// True when every value is an integer in [0, 255] (a centroid set storable as uint8).
bool AllBytes(std::span<const float> values);

// Index of the first NaN or infinity, or values.size().
size_t FirstNonFinite(std::span<const float> values);
size_t FirstNonFinite(std::span<const double> values);

// Index of the first byte of an invalid UTF-8 sequence (overlong forms, surrogates and code
// points above U+10FFFF are invalid), or bytes.size().
size_t FirstInvalidUtf8(std::span<const char> bytes);

}  // namespace cpfloc::array_checks
