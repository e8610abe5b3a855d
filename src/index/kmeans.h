// Lloyd's k-means with k-means++ seeding on a subset of uint8 descriptors: the building block of
// both levels of the hierarchical vocabulary (vocabulary_training.h).
#pragma once

#include <cstdint>
#include <span>
#include <vector>

namespace cpfloc {
class Progress;
}

namespace cpfloc::index_internal {

struct KMeansSettings {
  uint32_t num_clusters = 0;      // k (upper bound: fewer when there are fewer distinct points)
  int max_iterations = 25;        // Lloyd iterations; stops earlier when no assignment changes
  uint64_t seed = 0;
  uint32_t seeding_sample_per_cluster = 32;  // k-means++ runs on at most k * this many points
  int num_threads = 1;
  Progress* progress = nullptr;   // advanced once per iteration when set
  bool allow_simd = true;
};

struct KMeansResult {
  // Non-empty clusters only, renumbered densely: num_clusters() <= settings.num_clusters.
  std::vector<float> centroids;       // num_clusters x 128
  std::vector<uint32_t> assignment;   // per member (same order as `members`): its cluster
  std::vector<uint32_t> counts;       // per cluster: members assigned (all >= 1)
  int iterations = 0;                 // Lloyd iterations run
  uint32_t num_clusters() const { return static_cast<uint32_t>(counts.size()); }
};

// Clusters descriptors[members[i] * 128 .. +128). `members` must be non-empty. Deterministic for
// a seed: integer centroid sums make the result independent of num_threads.
KMeansResult RunKMeans(const uint8_t* descriptors, std::span<const uint32_t> members,
                       const KMeansSettings& settings);

}  // namespace cpfloc::index_internal
