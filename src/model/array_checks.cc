#include "model/array_checks.h"

#include <algorithm>
#include <bit>

namespace cpfloc::array_checks {
namespace {

template <typename T>
T MaxOf(std::span<const T> values) {
  T max_value = 0;
  for (const T v : values) max_value = std::max(max_value, v);
  return max_value;
}

template <typename T>
size_t FirstAtLeastOf(std::span<const T> values, uint64_t limit) {
  for (size_t i = 0; i < values.size(); ++i) {
    if (values[i] >= limit) return i;
  }
  return values.size();
}

// Counting violations (rather than returning at the first) keeps the loop branch-free.
size_t CountDecreases(std::span<const uint32_t> values) {
  size_t count = 0;
  const size_t n = values.size();
  const uint32_t* v = values.data();
  for (size_t i = 0; i + 1 < n; ++i) count += v[i + 1] < v[i];
  return count;
}

}  // namespace

uint32_t MaxValue(std::span<const uint32_t> values) { return MaxOf(values); }
uint16_t MaxValue(std::span<const uint16_t> values) { return MaxOf(values); }
uint64_t MaxValue(std::span<const uint64_t> values) { return MaxOf(values); }

bool AllBytes(std::span<const float> values) {
  bool all = true;  // no early exit: vectorised like the other scans
  for (const float v : values) all &= v >= 0.0f && v <= 255.0f && v == static_cast<float>(static_cast<int>(v));
  return all;
}

size_t FirstAtLeast(std::span<const uint32_t> values, uint64_t limit) {
  if (values.empty() || MaxValue(values) < limit) return values.size();
  return FirstAtLeastOf(values, limit);
}

size_t FirstAtLeast(std::span<const uint16_t> values, uint64_t limit) {
  if (values.empty() || MaxValue(values) < limit) return values.size();
  return FirstAtLeastOf(values, limit);
}

size_t FirstDecrease(std::span<const uint32_t> values) {
  if (CountDecreases(values) == 0) return values.size();
  for (size_t i = 0; i + 1 < values.size(); ++i) {
    if (values[i + 1] < values[i]) return i;
  }
  return values.size();
}

size_t FirstNonFinite(std::span<const float> values) {
  // NaN and infinity are the values whose exponent bits are all ones.
  constexpr uint32_t kExponent = 0x7f800000u;
  uint32_t non_finite = 0;
  for (const float v : values) {
    non_finite |= static_cast<uint32_t>((std::bit_cast<uint32_t>(v) & kExponent) == kExponent);
  }
  if (non_finite == 0) return values.size();
  for (size_t i = 0; i < values.size(); ++i) {
    if ((std::bit_cast<uint32_t>(values[i]) & kExponent) == kExponent) return i;
  }
  return values.size();
}

size_t FirstNonFinite(std::span<const double> values) {
  constexpr uint64_t kExponent = 0x7ff0000000000000ull;
  for (size_t i = 0; i < values.size(); ++i) {
    if ((std::bit_cast<uint64_t>(values[i]) & kExponent) == kExponent) return i;
  }
  return values.size();
}

size_t FirstInvalidUtf8(std::span<const char> bytes) {
  const size_t n = bytes.size();
  size_t i = 0;
  while (i < n) {
    const auto b0 = static_cast<uint8_t>(bytes[i]);
    if (b0 < 0x80) {
      ++i;
      continue;
    }
    size_t length = 0;
    uint32_t code_point = 0;
    uint32_t min_code_point = 0;
    if ((b0 & 0xe0) == 0xc0) {
      length = 2, code_point = b0 & 0x1f, min_code_point = 0x80;
    } else if ((b0 & 0xf0) == 0xe0) {
      length = 3, code_point = b0 & 0x0f, min_code_point = 0x800;
    } else if ((b0 & 0xf8) == 0xf0) {
      length = 4, code_point = b0 & 0x07, min_code_point = 0x10000;
    } else {
      return i;  // a continuation byte or 0xf8..0xff cannot start a sequence
    }
    if (n - i < length) return i;
    for (size_t k = 1; k < length; ++k) {
      const auto b = static_cast<uint8_t>(bytes[i + k]);
      if ((b & 0xc0) != 0x80) return i;
      code_point = (code_point << 6) | (b & 0x3f);
    }
    if (code_point < min_code_point || code_point > 0x10ffff ||
        (code_point >= 0xd800 && code_point <= 0xdfff)) {
      return i;
    }
    i += length;
  }
  return n;
}

}  // namespace cpfloc::array_checks
