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

// The keys of a stable subsequence of the sorted matches: kept_from[j] is the old index of new
// match j (ascending). Each key of `keys` whose match was kept becomes (point, j), in the same
// order, so `kept_keys` is sorted by point for the new matches without sorting again.
// `old_to_new` is scratch.
void KeepSortedKeys(std::span<const uint64_t> keys, std::span<const uint32_t> kept_from,
                    std::vector<uint32_t>* old_to_new, std::vector<uint64_t>* kept_keys);

inline uint32_t KeyPoint(uint64_t key) { return static_cast<uint32_t>(key >> 32); }
inline uint32_t KeyMatch(uint64_t key) { return static_cast<uint32_t>(key); }

}  // namespace cpfloc
