#include "matching/inverted_file_matcher.h"

#include <algorithm>
#include <bit>
#include <string>

namespace cpfloc {
namespace {

// Writes every entry index and distance unconditionally and advances only on a hit: the loop has
// no data-dependent branch, which matters at ~1% hit rate over ~550 entries per word.
// `entries` and `distances` must hold end - begin + 1 slots.
template <uint32_t kWords>
uint32_t ScanWordFixed(const uint64_t* signatures, uint32_t begin, uint32_t end,
                       const uint64_t* query_signature, uint32_t hamming_threshold,
                       uint32_t* entries, uint32_t* distances) {
  uint64_t q[kWords];
  for (uint32_t w = 0; w < kWords; ++w) q[w] = query_signature[w];
  uint32_t count = 0;
  const uint64_t* s = signatures + static_cast<size_t>(begin) * kWords;
  for (uint32_t e = begin; e < end; ++e, s += kWords) {
    uint32_t h = 0;
    for (uint32_t w = 0; w < kWords; ++w) h += static_cast<uint32_t>(std::popcount(q[w] ^ s[w]));
    entries[count] = e;
    distances[count] = h;
    count += h <= hamming_threshold ? 1u : 0u;
  }
  return count;
}

uint32_t ScanWordGeneric(const uint64_t* signatures, uint32_t words_per_signature, uint32_t begin,
                         uint32_t end, const uint64_t* query_signature, uint32_t hamming_threshold,
                         uint32_t* entries, uint32_t* distances) {
  uint32_t count = 0;
  for (uint32_t e = begin; e < end; ++e) {
    const uint64_t* s = signatures + static_cast<size_t>(e) * words_per_signature;
    uint32_t h = 0;
    for (uint32_t w = 0; w < words_per_signature; ++w) {
      h += static_cast<uint32_t>(std::popcount(query_signature[w] ^ s[w]));
    }
    entries[count] = e;
    distances[count] = h;
    count += h <= hamming_threshold ? 1u : 0u;
  }
  return count;
}

}  // namespace

Status MatchAgainstInvertedFile(const InvertedFileView& inverted_file,
                                std::span<const uint32_t> query_words,
                                std::span<const uint64_t> query_signatures,
                                uint32_t hamming_threshold, MatchingScratch& scratch,
                                std::vector<Match>& matches) {
  matches.clear();
  const uint32_t words_per_signature = inverted_file.words_per_signature;
  if (words_per_signature == 0) {
    return InvalidArgumentError("inverted file: words_per_signature is 0 (must be >= 1)");
  }
  if (query_signatures.size() != query_words.size() * words_per_signature) {
    return InvalidArgumentError(
        "query signatures: " + std::to_string(query_signatures.size()) +
        " uint64 values for " + std::to_string(query_words.size()) + " descriptors, expected " +
        std::to_string(query_words.size() * words_per_signature) + " (" +
        std::to_string(words_per_signature) + " per signature)");
  }
  for (size_t i = 0; i < query_words.size(); ++i) {
    if (query_words[i] >= inverted_file.num_words && query_words[i] != kNoWord) {
      return InvalidArgumentError("query descriptor " + std::to_string(i) + ": word " +
                                  std::to_string(query_words[i]) + " >= num_words " +
                                  std::to_string(inverted_file.num_words));
    }
  }

  const uint64_t* signatures = inverted_file.entry_signatures.data();
  for (size_t i = 0; i < query_words.size(); ++i) {
    const uint32_t word = query_words[i];
    if (word == kNoWord) continue;
    const uint32_t begin = inverted_file.begin(word), end = inverted_file.end(word);
    if (end <= begin) continue;
    const size_t needed = static_cast<size_t>(end - begin) + 1;
    if (scratch.candidate_entries.size() < needed) {
      scratch.candidate_entries.resize(needed);
      scratch.candidate_distances.resize(needed);
    }
    uint32_t* entries = scratch.candidate_entries.data();
    uint32_t* distances = scratch.candidate_distances.data();
    const uint64_t* query_signature = query_signatures.data() + i * words_per_signature;
    uint32_t count = 0;
    if (words_per_signature == 1) {
      count = ScanWordFixed<1>(signatures, begin, end, query_signature, hamming_threshold, entries,
                               distances);
    } else if (words_per_signature == 2) {
      count = ScanWordFixed<2>(signatures, begin, end, query_signature, hamming_threshold, entries,
                               distances);
    } else {
      count = ScanWordGeneric(signatures, words_per_signature, begin, end, query_signature,
                              hamming_threshold, entries, distances);
    }
    if (count == 0) continue;

    const size_t first = matches.size();
    const uint32_t query_index = static_cast<uint32_t>(i);
    for (uint32_t c = 0; c < count; ++c) {
      Match m;
      m.query_index = query_index;
      m.point_id = inverted_file.entry_point_ids[entries[c]];
      m.hamming_distance = distances[c];
      matches.push_back(m);
    }
    if (count > 1) {
      // Order by point, then distance, so a duplicated (q, p) keeps its smaller distance.
      auto run_begin = matches.begin() + static_cast<std::ptrdiff_t>(first);
      std::sort(run_begin, matches.end(), [](const Match& a, const Match& b) {
        return a.point_id != b.point_id ? a.point_id < b.point_id
                                        : a.hamming_distance < b.hamming_distance;
      });
      auto unique_end = std::unique(run_begin, matches.end(), [](const Match& a, const Match& b) {
        return a.point_id == b.point_id;
      });
      matches.erase(unique_end, matches.end());
    }
  }
  return Status::Ok();
}

}  // namespace cpfloc
