// The floor of a query (docs/BENCHMARKS.md "Localizer latency against the floor"): the least
// work any implementation of this method must do for it, executed by the fastest kernels the
// machine has, so that cpfloc's stages can be reported against it in the same run.
//
// What counts:
// - quantization: n x (C + p W / C) int8 dot products of 128 dimensions (n descriptors, C coarse
//   centroids, p coarse probes, W words: the coarse pass plus p cells of mean size), by the
//   quantizer's fastest int8 tile kernel (AVX-512 VNNI where present) against one block of that
//   many centroids that stays in cache: multiply-adds at the machine's peak, with no selection of
//   the nearest, no re-ranking and no walk through the cells' memory.
// - matching: every inverted-list entry of every distinct word of the query read once (its
//   signature: 8 B per entry at B = 64), and one popcount distance per (descriptor, entry of its
//   word) pair compared with tau, counted, not stored (VPOPCNTQ where present).
// What does not: the Hamming embedding, the grouping of descriptors by word (done beforehand),
// reading the point ids of the hits, building matches, and every later stage (ratio test,
// voting, visibility, selection, RANSAC, refinement), which the floor counts as free.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "index/hamming_embedding.h"
#include "index/quantizer.h"
#include "model/model.h"
#include "pipeline/query.h"
#include "util/status.h"

namespace cpfloc::bench {

// A query's words and signatures, grouped by word (computed once, outside any timing).
struct FloorQuery {
  size_t num_descriptors = 0;
  std::vector<uint32_t> group_words;    // distinct words, ascending
  std::vector<uint32_t> group_offsets;  // group g: signatures [offsets[g], offsets[g + 1])
  std::vector<uint64_t> signatures;     // grouped, words_per_signature each
  std::vector<uint8_t> descriptors;     // n x 128
  std::vector<int16_t> widened;         // the same as int16 (for the AVX2 tile kernel)
  uint64_t entries = 0;                 // entries of the distinct words
  uint64_t pairs = 0;                   // (descriptor, entry of its word) pairs
};

struct FloorTimes {
  double quantization_ms = 0;
  double matching_ms = 0;
  uint64_t hits = 0;  // pairs with h <= tau (kept so that the scan is not optimized away)
};

class WorkFloor {
 public:
  static StatusOr<WorkFloor> Create(const Model& model, uint32_t coarse_probes,
                                    uint32_t hamming_threshold);

  // Words (the quantizer at the same probes) and signatures of the query; zero rows skipped.
  StatusOr<FloorQuery> Prepare(const QueryView& query) const;
  FloorTimes Measure(const FloorQuery& query) const;

  // Dot products per descriptor: C + p W / C, rounded up to whole 16-centroid panels.
  uint32_t dots_per_descriptor() const { return num_panels_ * 16; }
  uint32_t signature_bytes() const { return 8 * words_per_signature_; }
  const char* quantization_kernel() const;
  const char* matching_kernel() const;

 private:
  WorkFloor() = default;
  const Model* model_ = nullptr;
  uint32_t coarse_probes_ = 2;
  uint32_t hamming_threshold_ = 19;
  uint32_t words_per_signature_ = 1;
  uint32_t num_panels_ = 0;
  std::vector<int8_t> panels_;  // num_panels_ int8 panels (their values do not matter)
  std::shared_ptr<Quantizer> quantizer_;
  std::shared_ptr<HammingEmbedder> embedder_;
};

}  // namespace cpfloc::bench
