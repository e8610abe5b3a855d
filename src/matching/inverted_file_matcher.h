// METHOD.md step 2: query descriptors against the inverted file of the compact model.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "matching/match.h"
#include "model/views.h"
#include "util/status.h"

namespace cpfloc {

// A query descriptor with this word takes part in no match (e.g. an all-zero descriptor row,
// which is no descriptor).
inline constexpr uint32_t kNoWord = 0xFFFFFFFFu;

// How the inverted lists are scanned; every choice gives the same matches in the same order.
struct MatchingOptions {
  // true: the query descriptors are grouped by word and each touched list is read once for all
  // descriptors of its word (lists in ascending word order, the next one prefetched); false: one
  // scan per descriptor, in query order (the original loop, kept for A/B runs).
  bool group_by_word = true;
  // false forces the portable scan (tests); true uses the AVX-512 VPOPCNTQ scan of 64-bit
  // signatures when the CPU has it.
  bool allow_simd = true;
  // > 1: the descriptors are split into that many contiguous chunks matched on their own threads
  // (each with its own thread's scratch), the matches concatenated in chunk order.
  uint32_t num_threads = 1;
  // Beyond the paper (a pose prior's step-2 slack, filtering/prior_region_matching.h): when
  // non-empty, one bit per model point (point p: bit p % 64 of word p / 64; a point beyond the
  // span is outside), and a hit farther than `region_threshold` is kept only for a point whose
  // bit is set. Dropped at the hit, so a threshold widened for the prior's region costs no match
  // copies outside it.
  std::span<const uint64_t> region_points;
  uint32_t region_threshold = 0;
  // With region_points: every hit needs a region point, whatever its distance (the prior's
  // region matching); region_threshold then only sets what MatchingScratch counts.
  bool region_at_every_distance = false;
};

// True when the CPU runs the AVX-512 VPOPCNTQ scan (avx512f + avx512vl + avx512vpopcntdq).
bool CpuHasAvx512Popcount();

// Reusable per-query buffers; after the first queries no call allocates. One per thread.
struct MatchingScratch {
  std::vector<uint32_t> candidate_entries;
  std::vector<uint32_t> candidate_distances;
  // Grouped scan: descriptors ordered by word (counting sort), and their hits before they are
  // put back in query order.
  std::vector<uint32_t> word_counts;        // num_words + 1
  std::vector<uint32_t> descriptors_by_word;
  std::vector<uint32_t> descriptor_hit_begin;  // per descriptor, into hits
  std::vector<uint32_t> descriptor_hit_count;
  // Every descriptor's hits as (entry, distance) in scan order, before their point ids are read.
  std::vector<uint32_t> raw_hit_entries;
  std::vector<uint32_t> raw_hit_distances;
  // A descriptor's kept hits before they become matches (8 bytes each instead of a Match's 48).
  struct Hit {
    uint32_t point_id;
    uint32_t distance;
  };
  std::vector<Hit> hits;
  // After a call with region_points: the hits within region_threshold before the region filter
  // (a point listed twice in a word counts twice), i.e. the whole map's match count there.
  size_t num_within_region_threshold = 0;
};

// Appends to `matches` (cleared first) one match {q <-> p} for every entry of q's word whose
// Hamming distance to s_q is <= hamming_threshold (tau) (and, with options.region_points, that
// is within region_threshold or of a region point). Matches come out grouped by query index,
// ascending; within a query by point id, ascending. A point has at most one entry per word; if a
// malformed inverted file lists it twice in a word, the pair (q, p) is kept once with the smaller
// distance. A point with entries in several words is matched through whichever word q falls in.
//
// query_words[i] is the word of query descriptor i; query_signatures holds
// query_words.size() * inverted_file.words_per_signature uint64 values (signature i at
// i * words_per_signature); kNoWord skips descriptor i. Errors (InvalidArgument): size
// mismatch, word >= num_words (other than kNoWord), words_per_signature of 0.
Status MatchAgainstInvertedFile(const InvertedFileView& inverted_file,
                                std::span<const uint32_t> query_words,
                                std::span<const uint64_t> query_signatures,
                                uint32_t hamming_threshold, MatchingScratch& scratch,
                                std::vector<Match>& matches, const MatchingOptions& options = {});

}  // namespace cpfloc
