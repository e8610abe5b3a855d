#include "index/kmeans.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <numeric>
#include <random>

#include "index/centroid_panels.h"
#include "index/deterministic_random.h"
#include "index/parallel_for.h"
#include "util/progress.h"

namespace cpfloc::index_internal {
namespace {

// Points per assignment task: small enough to balance two threads, large enough to amortise.
constexpr size_t kAssignChunk = 2048;
// Rows converted to float at once inside a task (fits L1/L2 with the score rows).
constexpr size_t kAssignBlock = 64;

uint32_t SquaredDistanceU8(const uint8_t* a, const uint8_t* b) {
  uint32_t sum = 0;
  for (int d = 0; d < kDim; ++d) {
    const int diff = static_cast<int>(a[d]) - static_cast<int>(b[d]);
    sum += static_cast<uint32_t>(diff * diff);
  }
  return sum;
}

uint32_t SquaredNormU8(const uint8_t* a) {
  uint32_t sum = 0;
  for (int d = 0; d < kDim; ++d) sum += static_cast<uint32_t>(a[d]) * a[d];
  return sum;
}

// Greedy k-means++ (Arthur & Vassilvitskii 2007, with the several-candidates refinement): each
// new centre is the best of a few D^2-sampled candidates by the resulting potential. Exact
// integer distances keep it deterministic. Stops early when every sample point coincides with a
// chosen centre, so all centres are distinct points.
std::vector<float> SeedPlusPlus(const uint8_t* descriptors, std::span<const uint32_t> members,
                                uint32_t k, uint32_t sample_per_cluster, std::mt19937_64& rng) {
  std::vector<uint32_t> sample(members.begin(), members.end());
  const size_t sample_size =
      std::min<size_t>(sample.size(), static_cast<size_t>(k) * sample_per_cluster);
  if (sample_size < sample.size()) {
    // Partial Fisher-Yates: the first sample_size entries become a uniform random subset.
    for (size_t i = 0; i < sample_size; ++i) {
      const size_t j = i + UniformIndex(rng, sample.size() - i);
      std::swap(sample[i], sample[j]);
    }
    sample.resize(sample_size);
  }
  auto point = [&](size_t i) { return descriptors + static_cast<size_t>(sample[i]) * kDim; };
  const size_t n = sample.size();
  const int candidates = 2 + static_cast<int>(std::log(static_cast<double>(k)));

  std::vector<float> centroids;
  centroids.reserve(static_cast<size_t>(k) * kDim);
  auto add_centre = [&](size_t i) {
    const uint8_t* p = point(i);
    for (int d = 0; d < kDim; ++d) centroids.push_back(static_cast<float>(p[d]));
  };
  const size_t first = UniformIndex(rng, n);
  add_centre(first);
  std::vector<uint32_t> min_distance(n);
  uint64_t total = 0;
  for (size_t i = 0; i < n; ++i) {
    min_distance[i] = SquaredDistanceU8(point(i), point(first));
    total += min_distance[i];
  }
  std::vector<uint32_t> trial(n), best_trial(n);
  for (uint32_t c = 1; c < k && total > 0; ++c) {
    uint64_t best_total = UINT64_MAX;
    size_t best_candidate = 0;
    for (int t = 0; t < candidates; ++t) {
      uint64_t r = UniformIndex(rng, total);
      size_t candidate = 0;
      while (r >= min_distance[candidate]) {
        r -= min_distance[candidate];
        ++candidate;
      }
      const uint8_t* centre = point(candidate);
      uint64_t trial_total = 0;
      for (size_t i = 0; i < n; ++i) {
        trial[i] = std::min(min_distance[i], SquaredDistanceU8(point(i), centre));
        trial_total += trial[i];
      }
      if (trial_total < best_total) {
        best_total = trial_total;
        best_candidate = candidate;
        best_trial.swap(trial);
      }
    }
    add_centre(best_candidate);
    min_distance.swap(best_trial);
    total = best_total;
  }
  return centroids;
}

struct ThreadState {
  std::vector<uint64_t> sums;    // k x 128
  std::vector<uint32_t> counts;  // k
  size_t changed = 0;
  std::vector<float> rows;       // kAssignBlock x 128
  std::vector<const float*> row_pointers;
  std::vector<float> score_rows;
  std::vector<uint32_t> best;
  std::vector<float> best_score;
};

}  // namespace

KMeansResult RunKMeans(const uint8_t* descriptors, std::span<const uint32_t> members,
                       const KMeansSettings& settings) {
  const Kernels& kernels = SelectKernels(settings.allow_simd);
  std::mt19937_64 rng(settings.seed);
  std::vector<float> centroids =
      SeedPlusPlus(descriptors, members, std::max<uint32_t>(1, settings.num_clusters),
                   std::max<uint32_t>(1, settings.seeding_sample_per_cluster), rng);
  const uint32_t k = static_cast<uint32_t>(centroids.size() / kDim);
  const size_t n = members.size();

  std::vector<uint32_t> assignment(n, UINT32_MAX);
  std::vector<float> distance(n, 0.0f);  // squared distance to the assigned centre
  const int threads = std::max(1, settings.num_threads);
  const size_t num_chunks = (n + kAssignChunk - 1) / kAssignChunk;
  std::vector<ThreadState> states(threads);

  // Assigns every member to its nearest centre; per-thread integer sums and counts.
  auto assign = [&](bool accumulate) {
    const uint32_t offsets[2] = {0, k};
    const CentroidPanels panels(centroids, offsets);
    for (ThreadState& s : states) {
      s.changed = 0;
      if (accumulate) {
        s.sums.assign(static_cast<size_t>(k) * kDim, 0);
        s.counts.assign(k, 0);
      }
      s.rows.resize(kAssignBlock * kDim);
      s.row_pointers.resize(kAssignBlock);
      s.score_rows.resize(static_cast<size_t>(kMaxTileQueries) * panels.max_group_slots());
      s.best.resize(kAssignBlock);
      s.best_score.resize(kAssignBlock);
    }
    ParallelFor(num_chunks, threads, [&](size_t chunk, int thread_index) {
      ThreadState& s = states[thread_index];
      const size_t chunk_end = std::min(n, (chunk + 1) * kAssignChunk);
      for (size_t begin = chunk * kAssignChunk; begin < chunk_end; begin += kAssignBlock) {
        const size_t count = std::min(kAssignBlock, chunk_end - begin);
        for (size_t i = 0; i < count; ++i) {
          DescriptorToFloat(descriptors + static_cast<size_t>(members[begin + i]) * kDim,
                            s.rows.data() + i * kDim);
          s.row_pointers[i] = s.rows.data() + i * kDim;
        }
        NearestInGroup(kernels, panels, 0, s.row_pointers.data(), count, s.best.data(),
                       s.best_score.data(), s.score_rows.data());
        for (size_t i = 0; i < count; ++i) {
          const size_t m = begin + i;
          const uint8_t* x = descriptors + static_cast<size_t>(members[m]) * kDim;
          const uint32_t cluster = s.best[i];
          if (assignment[m] != cluster) ++s.changed;
          assignment[m] = cluster;
          distance[m] = std::max(0.0f, s.best_score[i] + static_cast<float>(SquaredNormU8(x)));
          if (accumulate) {
            uint64_t* sum = s.sums.data() + static_cast<size_t>(cluster) * kDim;
            for (int d = 0; d < kDim; ++d) sum[d] += x[d];
            ++s.counts[cluster];
          }
        }
      }
    });
    size_t changed = 0;
    for (const ThreadState& s : states) changed += s.changed;
    return changed;
  };

  KMeansResult result;
  bool assignment_is_current = false;
  for (int iteration = 0; iteration < settings.max_iterations; ++iteration) {
    const size_t changed = assign(true);
    result.iterations = iteration + 1;
    if (settings.progress != nullptr) settings.progress->Advance();
    if (changed == 0) {
      // Converged: the centres are already the means of this assignment.
      assignment_is_current = true;
      break;
    }
    std::vector<uint64_t> sums(static_cast<size_t>(k) * kDim, 0);
    std::vector<uint32_t> counts(k, 0);
    for (const ThreadState& s : states) {
      for (size_t i = 0; i < sums.size(); ++i) sums[i] += s.sums[i];
      for (uint32_t c = 0; c < k; ++c) counts[c] += s.counts[c];
    }
    // Empty clusters are re-seeded at the points farthest from their centres (distinct points,
    // ties broken by index) so that the k words keep covering the data.
    std::vector<uint32_t> empty;
    for (uint32_t c = 0; c < k; ++c) {
      if (counts[c] == 0) empty.push_back(c);
    }
    if (!empty.empty()) {
      std::vector<uint32_t> order(n);
      std::iota(order.begin(), order.end(), 0u);
      const size_t take = std::min(order.size(), empty.size());
      std::partial_sort(order.begin(), order.begin() + take, order.end(),
                        [&](uint32_t a, uint32_t b) {
                          return distance[a] != distance[b] ? distance[a] > distance[b] : a < b;
                        });
      for (size_t e = 0; e < take; ++e) {
        if (distance[order[e]] <= 0.0f) break;
        const uint8_t* x = descriptors + static_cast<size_t>(members[order[e]]) * kDim;
        float* centre = centroids.data() + static_cast<size_t>(empty[e]) * kDim;
        for (int d = 0; d < kDim; ++d) centre[d] = static_cast<float>(x[d]);
      }
    }
    for (uint32_t c = 0; c < k; ++c) {
      if (counts[c] == 0) continue;
      float* centre = centroids.data() + static_cast<size_t>(c) * kDim;
      const uint64_t* sum = sums.data() + static_cast<size_t>(c) * kDim;
      const double inverse = 1.0 / counts[c];
      for (int d = 0; d < kDim; ++d) centre[d] = static_cast<float>(sum[d] * inverse);
    }
  }
  if (!assignment_is_current) assign(false);

  // Drop clusters left empty by the final assignment and renumber densely.
  std::vector<uint32_t> counts(k, 0);
  for (uint32_t c : assignment) ++counts[c];
  std::vector<uint32_t> renumber(k, UINT32_MAX);
  for (uint32_t c = 0; c < k; ++c) {
    if (counts[c] == 0) continue;
    renumber[c] = result.num_clusters();
    result.counts.push_back(counts[c]);
    const float* centre = centroids.data() + static_cast<size_t>(c) * kDim;
    result.centroids.insert(result.centroids.end(), centre, centre + kDim);
  }
  result.assignment.resize(n);
  for (size_t i = 0; i < n; ++i) result.assignment[i] = renumber[assignment[i]];
  return result;
}

}  // namespace cpfloc::index_internal
