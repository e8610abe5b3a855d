#include "matching/inverted_file_matcher.h"

#include <immintrin.h>

#include <algorithm>
#include <bit>
#include <string>

#include "index/parallel_for.h"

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

// Descriptors of one word scanned together by the SIMD kernel (one pass over the list per batch).
constexpr uint32_t kScanBatch = 8;
// Cache lines of the next list prefetched while the current one is scanned.
constexpr uint32_t kPrefetchLines = 4;

// One pass over the 64-bit signatures [begin, end) for kCount descriptors: 8 entries per step,
// VPOPCNTQ distances, the hits compressed into entries / distances of each descriptor (slot d at
// d * stride; stride >= end - begin + 8). Same hits, same order as ScanWordFixed<1> per
// descriptor. A fixed count keeps the signatures in registers, and the ~90 % of steps without
// any hit take one well-predicted branch.
template <uint32_t kCount>
__attribute__((target("avx512f,avx512vl,avx512vpopcntdq"))) void ScanBatch64Fixed(
    const uint64_t* signatures, uint32_t begin, uint32_t end, const uint64_t* const* queries,
    uint32_t hamming_threshold, uint32_t* entries, uint32_t* distances, size_t stride,
    uint32_t* hit_counts) {
  __m512i q[kCount];
  for (uint32_t d = 0; d < kCount; ++d) {
    q[d] = _mm512_set1_epi64(static_cast<long long>(*queries[d]));
    hit_counts[d] = 0;
  }
  const __m512i tau = _mm512_set1_epi64(hamming_threshold);
  const __m256i lane = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
  for (uint32_t e = begin; e < end; e += 8) {
    const __mmask8 valid = end - e >= 8 ? static_cast<__mmask8>(0xFF)
                                        : static_cast<__mmask8>((1u << (end - e)) - 1);
    const __m512i s = _mm512_maskz_loadu_epi64(valid, signatures + e);
    __m512i h[kCount];
    __mmask8 hit[kCount];
    unsigned any = 0;
    for (uint32_t d = 0; d < kCount; ++d) {
      h[d] = _mm512_popcnt_epi64(_mm512_xor_si512(s, q[d]));
      hit[d] = _mm512_mask_cmple_epu64_mask(valid, h[d], tau);
      any |= hit[d];
    }
    if (any == 0) continue;
    const __m256i index = _mm256_add_epi32(_mm256_set1_epi32(static_cast<int>(e)), lane);
    for (uint32_t d = 0; d < kCount; ++d) {
      if (hit[d] == 0) continue;
      uint32_t* out_entries = entries + d * stride + hit_counts[d];
      uint32_t* out_distances = distances + d * stride + hit_counts[d];
      _mm256_mask_compressstoreu_epi32(out_entries, hit[d], index);
      _mm256_mask_compressstoreu_epi32(out_distances, hit[d], _mm512_maskz_cvtepi64_epi32(static_cast<__mmask8>(0xFF), h[d]));
      hit_counts[d] += static_cast<uint32_t>(std::popcount(static_cast<unsigned>(hit[d])));
    }
  }
}

// ScanBatch64Fixed for `count` (1..kScanBatch) descriptors.
void ScanBatch64Avx512(const uint64_t* signatures, uint32_t begin, uint32_t end,
                       const uint64_t* const* queries, uint32_t count, uint32_t hamming_threshold,
                       uint32_t* entries, uint32_t* distances, size_t stride, uint32_t* hit_counts) {
  using Scan = void (*)(const uint64_t*, uint32_t, uint32_t, const uint64_t* const*, uint32_t,
                        uint32_t*, uint32_t*, size_t, uint32_t*);
  static constexpr Scan kScans[kScanBatch] = {
      &ScanBatch64Fixed<1>, &ScanBatch64Fixed<2>, &ScanBatch64Fixed<3>, &ScanBatch64Fixed<4>,
      &ScanBatch64Fixed<5>, &ScanBatch64Fixed<6>, &ScanBatch64Fixed<7>, &ScanBatch64Fixed<8>};
  if (count == 0 || count > kScanBatch) return;
  kScans[count - 1](signatures, begin, end, queries, hamming_threshold, entries, distances, stride,
                    hit_counts);
}

bool CpuHasAvx512PopcountImpl() {
  __builtin_cpu_init();
  return __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512vl") &&
         __builtin_cpu_supports("avx512vpopcntdq");
}

// Scans the list of one word for one descriptor with the portable kernels.
uint32_t ScanWord(const uint64_t* signatures, uint32_t words_per_signature, uint32_t begin,
                  uint32_t end, const uint64_t* query_signature, uint32_t hamming_threshold,
                  uint32_t* entries, uint32_t* distances) {
  if (words_per_signature == 1) {
    return ScanWordFixed<1>(signatures, begin, end, query_signature, hamming_threshold, entries,
                            distances);
  }
  if (words_per_signature == 2) {
    return ScanWordFixed<2>(signatures, begin, end, query_signature, hamming_threshold, entries,
                            distances);
  }
  return ScanWordGeneric(signatures, words_per_signature, begin, end, query_signature,
                         hamming_threshold, entries, distances);
}

// The hits a pose prior's region admits (MatchingOptions::region_points); default: all.
struct HitFilter {
  const uint64_t* region_points = nullptr;
  size_t num_region_words = 0;  // a point beyond the bits is outside the region
  uint32_t region_threshold = 0;
  bool region_at_every_distance = false;
  bool Keeps(uint32_t point, uint32_t distance) const {
    if (region_points == nullptr) return true;
    if (distance <= region_threshold && !region_at_every_distance) return true;
    const size_t word = point >> 6;
    return word < num_region_words && ((region_points[word] >> (point & 63)) & 1) != 0;
  }
};

using Hit = MatchingScratch::Hit;

// Appends the `count` hits of one descriptor that `filter` keeps to `out`, ordered by point and
// with a duplicated point (a malformed list) kept once at its smaller distance.
void CollectHits(const InvertedFileView& inverted_file, const uint32_t* entries,
                 const uint32_t* distances, uint32_t count, const HitFilter& filter,
                 std::vector<Hit>& out, size_t& num_within_region_threshold) {
  const size_t first = out.size();
  for (uint32_t c = 0; c < count; ++c) {
    const Hit hit{inverted_file.entry_point_ids[entries[c]], distances[c]};
    num_within_region_threshold += hit.distance <= filter.region_threshold ? 1 : 0;
    if (filter.Keeps(hit.point_id, hit.distance)) out.push_back(hit);
  }
  if (out.size() - first > 1) {
    auto run_begin = out.begin() + static_cast<std::ptrdiff_t>(first);
    std::sort(run_begin, out.end(), [](const Hit& a, const Hit& b) {
      return a.point_id != b.point_id ? a.point_id < b.point_id : a.distance < b.distance;
    });
    auto unique_end = std::unique(run_begin, out.end(), [](const Hit& a, const Hit& b) {
      return a.point_id == b.point_id;
    });
    out.erase(unique_end, out.end());
  }
}

// The matches of descriptor `query_index` from its hits [first, first + count).
void AppendMatches(uint32_t query_index, const Hit* first, uint32_t count, std::vector<Match>& out) {
  for (uint32_t c = 0; c < count; ++c) {
    Match& m = out.emplace_back();
    m.query_index = query_index;
    m.point_id = first[c].point_id;
    m.hamming_distance = first[c].distance;
  }
}

void EnsureCandidateSlots(size_t needed, MatchingScratch& scratch) {
  if (scratch.candidate_entries.size() < needed) {
    scratch.candidate_entries.resize(needed);
    scratch.candidate_distances.resize(needed);
  }
}

// The original loop: one scan per descriptor, in query order.
void MatchPerDescriptor(const InvertedFileView& inverted_file, std::span<const uint32_t> query_words,
                        std::span<const uint64_t> query_signatures, uint32_t hamming_threshold,
                        const HitFilter& filter, MatchingScratch& scratch, std::vector<Match>& matches) {
  const uint32_t words_per_signature = inverted_file.words_per_signature;
  const uint64_t* signatures = inverted_file.entry_signatures.data();
  for (size_t i = 0; i < query_words.size(); ++i) {
    const uint32_t word = query_words[i];
    if (word == kNoWord) continue;
    const uint32_t begin = inverted_file.begin(word), end = inverted_file.end(word);
    if (end <= begin) continue;
    EnsureCandidateSlots(static_cast<size_t>(end - begin) + 1, scratch);
    uint32_t* entries = scratch.candidate_entries.data();
    uint32_t* distances = scratch.candidate_distances.data();
    const uint32_t count = ScanWord(signatures, words_per_signature, begin, end,
                                    query_signatures.data() + i * words_per_signature,
                                    hamming_threshold, entries, distances);
    if (count > 0) {
      scratch.hits.clear();
      CollectHits(inverted_file, entries, distances, count, filter, scratch.hits,
                  scratch.num_within_region_threshold);
      AppendMatches(static_cast<uint32_t>(i), scratch.hits.data(),
                    static_cast<uint32_t>(scratch.hits.size()), matches);
    }
  }
}

// Descriptors grouped by word (counting sort), lists visited in ascending word order with the
// next one prefetched, each list read once per batch of its descriptors; the hits are then put
// back in query order.
void MatchGroupedByWord(const InvertedFileView& inverted_file, std::span<const uint32_t> query_words,
                        std::span<const uint64_t> query_signatures, uint32_t hamming_threshold,
                        bool simd, const HitFilter& filter, MatchingScratch& scratch,
                        std::vector<Match>& matches) {
  const uint32_t words_per_signature = inverted_file.words_per_signature;
  const uint64_t* signatures = inverted_file.entry_signatures.data();
  const size_t n = query_words.size();
  std::vector<uint32_t>& counts = scratch.word_counts;
  counts.assign(static_cast<size_t>(inverted_file.num_words) + 1, 0);
  for (size_t i = 0; i < n; ++i) {
    const uint32_t word = query_words[i];
    if (word != kNoWord && inverted_file.end(word) > inverted_file.begin(word)) ++counts[word + 1];
  }
  for (size_t w = 1; w < counts.size(); ++w) counts[w] += counts[w - 1];
  const uint32_t num_scanned = counts.back();
  scratch.descriptors_by_word.resize(num_scanned);
  for (size_t i = 0; i < n; ++i) {
    const uint32_t word = query_words[i];
    if (word != kNoWord && inverted_file.end(word) > inverted_file.begin(word)) {
      scratch.descriptors_by_word[counts[word]++] = static_cast<uint32_t>(i);
    }
  }
  scratch.descriptor_hit_begin.assign(n, 0);
  scratch.descriptor_hit_count.assign(n, 0);
  scratch.hits.clear();
  std::vector<uint32_t>& raw_entries = scratch.raw_hit_entries;
  std::vector<uint32_t>& raw_distances = scratch.raw_hit_distances;
  raw_entries.clear();
  raw_distances.clear();
  const bool batch_simd = simd && words_per_signature == 1;

  const uint32_t* order = scratch.descriptors_by_word.data();
  for (uint32_t g = 0; g < num_scanned;) {
    const uint32_t word = query_words[order[g]];
    uint32_t g_end = g + 1;
    while (g_end < num_scanned && query_words[order[g_end]] == word) ++g_end;
    if (g_end < num_scanned) {
      const uint64_t* next = inverted_file.signature(inverted_file.begin(query_words[order[g_end]]));
      for (uint32_t line = 0; line < kPrefetchLines; ++line) __builtin_prefetch(next + 8 * line);
    }
    const uint32_t begin = inverted_file.begin(word), end = inverted_file.end(word);
    const size_t stride = static_cast<size_t>(end - begin) + 8;
    for (uint32_t b = g; b < g_end; b += kScanBatch) {
      const uint32_t batch = std::min(kScanBatch, g_end - b);
      EnsureCandidateSlots(stride * batch, scratch);
      uint32_t* entries = scratch.candidate_entries.data();
      uint32_t* distances = scratch.candidate_distances.data();
      uint32_t hit_counts[kScanBatch];
      if (batch_simd) {
        const uint64_t* queries[kScanBatch];
        for (uint32_t d = 0; d < batch; ++d) queries[d] = query_signatures.data() + order[b + d];
        ScanBatch64Avx512(signatures, begin, end, queries, batch, hamming_threshold, entries,
                          distances, stride, hit_counts);
      } else {
        for (uint32_t d = 0; d < batch; ++d) {
          hit_counts[d] = ScanWord(signatures, words_per_signature, begin, end,
                                   query_signatures.data() + size_t{order[b + d]} * words_per_signature,
                                   hamming_threshold, entries + d * stride, distances + d * stride);
        }
      }
      // Kept as entry indices for now: their point ids are read below, all at once.
      for (uint32_t d = 0; d < batch; ++d) {
        const uint32_t i = order[b + d];
        scratch.descriptor_hit_begin[i] = static_cast<uint32_t>(raw_entries.size());
        scratch.descriptor_hit_count[i] = hit_counts[d];
        raw_entries.insert(raw_entries.end(), entries + d * stride, entries + d * stride + hit_counts[d]);
        raw_distances.insert(raw_distances.end(), distances + d * stride,
                             distances + d * stride + hit_counts[d]);
      }
    }
    g = g_end;
  }

  // The hits' point ids: one random read each into an array of MBs (the lists have left the
  // caches). Read in scan order with the reads requested kIdsAhead hits ahead, they overlap;
  // read right after each list's scan, each waited for memory on its own.
  constexpr size_t kIdsAhead = 32;
  const uint32_t* point_ids = inverted_file.entry_point_ids.data();
  const size_t num_raw = raw_entries.size();
  size_t prefetched = 0;
  for (uint32_t g = 0; g < num_scanned; ++g) {
    const uint32_t i = order[g];
    const uint32_t begin = scratch.descriptor_hit_begin[i], count = scratch.descriptor_hit_count[i];
    for (const size_t until = std::min(num_raw, size_t{begin} + count + kIdsAhead); prefetched < until;
         ++prefetched) {
      __builtin_prefetch(point_ids + raw_entries[prefetched]);
    }
    const size_t before = scratch.hits.size();
    if (count > 0) {
      CollectHits(inverted_file, raw_entries.data() + begin, raw_distances.data() + begin, count,
                  filter, scratch.hits, scratch.num_within_region_threshold);
    }
    scratch.descriptor_hit_begin[i] = static_cast<uint32_t>(before);
    scratch.descriptor_hit_count[i] = static_cast<uint32_t>(scratch.hits.size() - before);
  }
  matches.reserve(matches.size() + scratch.hits.size());
  for (size_t i = 0; i < n; ++i) {
    const uint32_t count = scratch.descriptor_hit_count[i];
    if (count == 0) continue;
    AppendMatches(static_cast<uint32_t>(i), scratch.hits.data() + scratch.descriptor_hit_begin[i], count,
                  matches);
  }
}

}  // namespace

bool CpuHasAvx512Popcount() {
  static const bool has = CpuHasAvx512PopcountImpl();
  return has;
}

Status MatchAgainstInvertedFile(const InvertedFileView& inverted_file,
                                std::span<const uint32_t> query_words,
                                std::span<const uint64_t> query_signatures,
                                uint32_t hamming_threshold, MatchingScratch& scratch,
                                std::vector<Match>& matches, const MatchingOptions& options) {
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
  HitFilter filter;
  if (!options.region_points.empty()) {
    filter.region_points = options.region_points.data();
    filter.num_region_words = options.region_points.size();
    filter.region_threshold = options.region_threshold;
    filter.region_at_every_distance = options.region_at_every_distance;
  }
  const bool simd = options.allow_simd && CpuHasAvx512Popcount();
  auto match_range = [&](size_t begin, size_t end, MatchingScratch& s, std::vector<Match>& out) {
    s.num_within_region_threshold = 0;
    const auto words = query_words.subspan(begin, end - begin);
    const auto sigs = query_signatures.subspan(begin * words_per_signature,
                                               (end - begin) * words_per_signature);
    if (options.group_by_word) {
      MatchGroupedByWord(inverted_file, words, sigs, hamming_threshold, simd, filter, s, out);
    } else {
      MatchPerDescriptor(inverted_file, words, sigs, hamming_threshold, filter, s, out);
    }
  };
  const size_t n = query_words.size();
  // Below this many descriptors per chunk a thread costs more than it saves.
  constexpr size_t kMinChunk = 256;
  const size_t chunks = std::min<size_t>(std::max(1u, options.num_threads), std::max<size_t>(1, n / kMinChunk));
  if (chunks <= 1) {
    match_range(0, n, scratch, matches);
    return Status::Ok();
  }
  std::vector<std::vector<Match>> chunk_matches(chunks);
  std::vector<size_t> chunk_within(chunks, 0);
  index_internal::ParallelFor(chunks, static_cast<int>(chunks), [&](size_t c, int thread) {
    const size_t begin = n * c / chunks, end = n * (c + 1) / chunks;
    thread_local MatchingScratch worker_scratch;
    MatchingScratch& s = thread == 0 ? scratch : worker_scratch;
    match_range(begin, end, s, chunk_matches[c]);
    chunk_within[c] = s.num_within_region_threshold;
    for (Match& m : chunk_matches[c]) m.query_index += static_cast<uint32_t>(begin);
  });
  for (const auto& part : chunk_matches) matches.insert(matches.end(), part.begin(), part.end());
  scratch.num_within_region_threshold = 0;
  for (size_t within : chunk_within) scratch.num_within_region_threshold += within;
  return Status::Ok();
}

}  // namespace cpfloc
