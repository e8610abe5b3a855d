// Matches ordered by point id: an LSD radix sort of (point id, match index) keys, stable, so
// equal points stay in match order. Stages that aggregate per point (the ratio test's Q(p), the
// visibility gather) walk the runs of equal points instead of hashing or reading at random.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "matching/match.h"

namespace cpfloc {

// keys: point id in the high 32 bits, match index in the low, ascending by point (then index).
// `buffer` is scratch of the same size. As many passes of up to 12 bits as the largest point id
// needs (none when every id is 0).
void SortMatchesByPoint(std::span<const Match> matches, std::vector<uint64_t>* keys,
                        std::vector<uint64_t>* buffer);

inline uint32_t KeyPoint(uint64_t key) { return static_cast<uint32_t>(key >> 32); }
inline uint32_t KeyMatch(uint64_t key) { return static_cast<uint32_t>(key); }

}  // namespace cpfloc
