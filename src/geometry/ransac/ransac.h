// RANSAC / MSAC, generic over an estimator, with optional local optimisation (LO-RANSAC) and a
// record of the best hypotheses (for the paper's principal-focal-length step). The best model is
// the lowest MSAC score (default) or, as in plain RANSAC (the paper), the most inliers.
//
// Estimator contract (written once, here):
//   using Model = ...;                        // copyable hypothesis type
//   static constexpr int kSampleSize;         // minimal sample size
//   size_t num_data() const;                  // number of correspondences
//   int GenerateModels(const size_t* sample, std::vector<Model>* models);
//                                             // minimal solver on kSampleSize indices; clears and
//                                             // fills `models`, returns their count
//   double ScoreModel(const Model& model, size_t* num_inliers) const;
//                                             // MSAC: sum over data of min(residual^2, threshold^2),
//                                             // lower is better; counts inliers (residual < threshold)
//   void InlierMask(const Model& model, std::vector<char>* mask) const;
//                                             // 1 for inliers, size num_data()
//   void Refine(Model* model) const;          // local optimisation on the model's inliers; only
//                                             // called when RansacOptions::enable_local_optimization
// Optional:
//   uint32_t SampleGroup(size_t i) const;     // data sharing a group (e.g. one image keypoint
//                                             // matched to two points) never share a sample
//
// Deterministic for a given seed (own 64-bit generator, no std distributions).
#pragma once

#include <algorithm>
#include <cmath>
#include <concepts>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "util/status.h"

namespace cpfloc {

// How RANSAC ranks hypotheses.
enum class RansacScoring {
  kMsac,         // lowest MSAC score (sum of min(residual^2, threshold^2)); ours
  kInlierCount,  // most inliers, the first found on a tie: plain RANSAC, the paper's
};

struct RansacOptions {
  size_t max_iterations = 1000;  // METHOD.md table: RANSAC iterations (aux, final) = 1000
  size_t min_iterations = 0;
  double confidence = 0.9999;  // adaptive stopping: P(at least one all-inlier sample)
  uint64_t seed = 0x5eed;
  bool enable_local_optimization = false;  // off = the paper's plain RANSAC (ablations)
  size_t lo_iterations = 3;  // refinements per new best model while the score improves
  RansacScoring scoring = RansacScoring::kMsac;
  // Keep the best N hypotheses by inlier count (PFL step: 10). 0 keeps none.
  size_t num_hypotheses_to_keep = 0;
  // Kept hypotheses with the same inlier count and MSAC score are the same hypothesis found
  // again (e.g. the same all-inlier sample, or LO converging to it): keep it once. false keeps
  // every one (the paper, which stores the top hypotheses of its loop as they come).
  bool deduplicate_hypotheses = true;
  // Which models are candidates for the kept list: false, every model scored (each of a
  // multi-solution sample's solutions, and LO's); true, only the best model of each sample (with
  // its LO refinements), as the authors' PFL loop stores "for each RANSAC round, the best
  // solution": a near-degenerate sample's second solution, with another focal, then never
  // enters the PFL median as a hypothesis of its own.
  bool keep_best_hypothesis_per_sample = false;

  Status Validate() const {
    if (max_iterations == 0) return InvalidArgumentError("RansacOptions.max_iterations = 0 must be >= 1");
    if (min_iterations > max_iterations) {
      return InvalidArgumentError("RansacOptions.min_iterations = " + std::to_string(min_iterations) +
                                  " must be <= max_iterations = " + std::to_string(max_iterations));
    }
    if (!(confidence > 0.0 && confidence < 1.0)) {
      return InvalidArgumentError("RansacOptions.confidence = " + std::to_string(confidence) +
                                  " must be in (0, 1)");
    }
    return Status::Ok();
  }
};

struct RansacStats {
  size_t iterations = 0;        // samples drawn
  size_t num_models = 0;        // hypotheses scored (minimal + LO)
  size_t num_lo_runs = 0;       // local optimisations run
  size_t num_inliers = 0;       // of the best model
  double score = 0.0;           // MSAC score of the best model (lower is better; computed with
                                // either scoring)
  double inlier_ratio = 0.0;
  std::vector<char> inlier_mask;       // size num_data
  std::vector<size_t> inlier_indices;  // ascending
};

template <typename Model>
struct RansacHypothesis {
  Model model;
  size_t num_inliers = 0;
  double score = 0.0;
};

template <typename Model>
struct RansacResult {
  bool success = false;  // a model with >= 1 inlier was found
  Model model{};
  RansacStats stats;
  // Best hypotheses, most inliers first (ties: lower score first with MSAC scoring, the earlier
  // found with inlier-count scoring).
  std::vector<RansacHypothesis<Model>> hypotheses;
};

namespace ransac_internal {

// splitmix64: small, fast, identical on every platform.
class Random {
 public:
  explicit Random(uint64_t seed) : state_(seed) {}
  uint64_t Next() {
    uint64_t z = (state_ += 0x9e3779b97f4a7c15ULL);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
  }
  // Uniform in [0, n): 53 random bits scaled (bias negligible for realistic n).
  size_t Below(size_t n) {
    const double unit = static_cast<double>(Next() >> 11) * 0x1.0p-53;
    const size_t k = static_cast<size_t>(unit * static_cast<double>(n));
    return k < n ? k : n - 1;
  }

 private:
  uint64_t state_;
};

inline size_t RequiredIterations(size_t num_inliers, size_t num_data, int sample_size,
                                 double confidence) {
  if (num_inliers == 0 || num_data == 0) return static_cast<size_t>(-1);
  const double inlier_ratio = static_cast<double>(num_inliers) / static_cast<double>(num_data);
  const double all_inlier_probability = std::pow(inlier_ratio, sample_size);
  if (all_inlier_probability >= 1.0) return 1;
  if (all_inlier_probability <= 0.0) return static_cast<size_t>(-1);
  const double needed = std::log(1.0 - confidence) / std::log(1.0 - all_inlier_probability);
  if (!std::isfinite(needed) || needed > 1e18) return static_cast<size_t>(-1);
  return static_cast<size_t>(std::ceil(needed));
}

template <typename Model>
void KeepHypothesis(const Model& model, size_t num_inliers, double score,
                    const RansacOptions& options, std::vector<RansacHypothesis<Model>>* kept) {
  const size_t capacity = options.num_hypotheses_to_keep;
  if (capacity == 0 || num_inliers == 0) return;
  if (options.deduplicate_hypotheses) {
    // Same inlier count and (relative) score: the same hypothesis found again.
    for (const RansacHypothesis<Model>& h : *kept) {
      if (h.num_inliers == num_inliers && std::abs(h.score - score) <= 1e-9 * std::max(1.0, score)) {
        return;
      }
    }
  }
  const bool by_score = options.scoring == RansacScoring::kMsac;
  const auto better = [by_score](const RansacHypothesis<Model>& a, const RansacHypothesis<Model>& b) {
    if (a.num_inliers != b.num_inliers) return a.num_inliers > b.num_inliers;
    return by_score && a.score < b.score;
  };
  RansacHypothesis<Model> candidate{model, num_inliers, score};
  if (kept->size() == capacity && !better(candidate, kept->back())) return;
  kept->insert(std::upper_bound(kept->begin(), kept->end(), candidate, better), candidate);
  if (kept->size() > capacity) kept->pop_back();
}

}  // namespace ransac_internal

template <typename Estimator>
RansacResult<typename Estimator::Model> Ransac(const Estimator& estimator,
                                               const RansacOptions& options) {
  using Model = typename Estimator::Model;
  constexpr int kSampleSize = Estimator::kSampleSize;
  RansacResult<Model> result;
  const size_t num_data = estimator.num_data();
  if (num_data < static_cast<size_t>(kSampleSize)) return result;

  // With sample groups, a minimal sample takes one datum per group: two correspondences of one
  // keypoint make a degenerate sample the solver would reject after the draw.
  constexpr bool kHasGroups = requires(const Estimator& e, size_t i) {
    { e.SampleGroup(i) } -> std::convertible_to<uint32_t>;
  };
  if constexpr (kHasGroups) {
    // At least kSampleSize groups, or no sample can be drawn (scan stops once they are found).
    uint32_t distinct[kSampleSize];
    int num_distinct = 0;
    for (size_t i = 0; i < num_data && num_distinct < kSampleSize; ++i) {
      const uint32_t group = estimator.SampleGroup(i);
      if (std::find(distinct, distinct + num_distinct, group) == distinct + num_distinct) {
        distinct[num_distinct++] = group;
      }
    }
    if (num_distinct < kSampleSize) return result;
  }
  const auto same = [&](size_t a, size_t b) {
    if constexpr (kHasGroups) return estimator.SampleGroup(a) == estimator.SampleGroup(b);
    else return a == b;
  };

  ransac_internal::Random random(options.seed);
  std::vector<Model> models;
  models.reserve(16);
  size_t sample[kSampleSize];
  size_t best_inliers = 0;
  double best_score = std::numeric_limits<double>::infinity();
  size_t required = options.max_iterations;

  const bool by_score = options.scoring == RansacScoring::kMsac;
  // keep_best_hypothesis_per_sample: the best model of the current sample, kept once it is done.
  RansacHypothesis<Model> sample_best;
  bool has_sample_best = false;
  const auto consider = [&](const Model& model, size_t num_inliers, double score) {
    ++result.stats.num_models;
    if (!options.keep_best_hypothesis_per_sample) {
      ransac_internal::KeepHypothesis(model, num_inliers, score, options, &result.hypotheses);
    } else if (!has_sample_best || (by_score ? score < sample_best.score
                                             : num_inliers > sample_best.num_inliers)) {
      sample_best = {model, num_inliers, score};
      has_sample_best = true;
    }
    if (by_score ? score < best_score : num_inliers > best_inliers) {
      best_score = score;
      best_inliers = num_inliers;
      result.model = model;
      return true;
    }
    return false;
  };

  size_t iteration = 0;
  for (; iteration < options.max_iterations; ++iteration) {
    if (iteration >= options.min_iterations && iteration >= required) break;
    // Distinct random sample, one datum per group (rejection: sample sizes are tiny; at least
    // kSampleSize groups exist, checked above).
    for (int k = 0; k < kSampleSize; ++k) {
      bool repeated = true;
      while (repeated) {
        sample[k] = random.Below(num_data);
        repeated = false;
        for (int j = 0; j < k; ++j) repeated |= sample[j] == sample[k] || same(sample[j], sample[k]);
      }
    }
    const int num_models = estimator.GenerateModels(sample, &models);
    has_sample_best = false;
    for (int m = 0; m < num_models; ++m) {
      size_t num_inliers = 0;
      const double score = estimator.ScoreModel(models[m], &num_inliers);
      if (!consider(models[m], num_inliers, score)) continue;
      if (options.enable_local_optimization && num_inliers > static_cast<size_t>(kSampleSize)) {
        Model refined = models[m];
        for (size_t lo = 0; lo < options.lo_iterations; ++lo) {
          ++result.stats.num_lo_runs;
          estimator.Refine(&refined);
          size_t refined_inliers = 0;
          const double refined_score = estimator.ScoreModel(refined, &refined_inliers);
          if (!consider(refined, refined_inliers, refined_score)) break;
        }
      }
      required = ransac_internal::RequiredIterations(best_inliers, num_data, kSampleSize,
                                                     options.confidence);
    }
    if (has_sample_best) {
      ransac_internal::KeepHypothesis(sample_best.model, sample_best.num_inliers, sample_best.score,
                                      options, &result.hypotheses);
    }
  }
  result.stats.iterations = iteration;
  if (best_inliers == 0) return result;
  result.success = true;
  result.stats.num_inliers = best_inliers;
  result.stats.score = best_score;
  result.stats.inlier_ratio = static_cast<double>(best_inliers) / static_cast<double>(num_data);
  estimator.InlierMask(result.model, &result.stats.inlier_mask);
  for (size_t i = 0; i < num_data; ++i) {
    if (result.stats.inlier_mask[i]) result.stats.inlier_indices.push_back(i);
  }
  return result;
}

}  // namespace cpfloc
