#include "index/vocabulary_training.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <random>
#include <string>

#include "index/deterministic_random.h"
#include "index/distance_kernels.h"
#include "index/kmeans.h"
#include "index/parallel_for.h"
#include "model/model_content.h"
#include "util/progress.h"

namespace cpfloc {

using index_internal::kDim;

Status VocabularyTrainingOptions::Validate() const {
  if (num_words == 0) {
    return InvalidArgumentError("VocabularyTrainingOptions.num_words is 0; must be >= 1");
  }
  if (num_coarse > num_words) {
    return InvalidArgumentError("VocabularyTrainingOptions.num_coarse is " +
                                std::to_string(num_coarse) + "; must be <= num_words (" +
                                std::to_string(num_words) + ")");
  }
  if (iterations < 1 || iterations > 1000) {
    return InvalidArgumentError("VocabularyTrainingOptions.iterations is " +
                                std::to_string(iterations) + "; must be in [1, 1000]");
  }
  if (max_training_descriptors == 0 || max_training_descriptors > UINT32_MAX) {
    return InvalidArgumentError("VocabularyTrainingOptions.max_training_descriptors is " +
                                std::to_string(max_training_descriptors) +
                                "; must be in [1, 2^32 - 1]");
  }
  if (num_threads > 256) {
    return InvalidArgumentError("VocabularyTrainingOptions.num_threads is " +
                                std::to_string(num_threads) + "; must be <= 256");
  }
  return Status::Ok();
}

VocabularyView TrainedVocabulary::view() const {
  VocabularyView v;
  v.num_coarse = num_coarse();
  v.num_words = num_words;
  v.coarse_centroids = coarse_centroids;
  v.coarse_word_offsets = coarse_word_offsets;
  v.word_centroids = word_centroids;
  return v;
}

void TrainedVocabulary::MoveInto(ModelContent& model) {
  model.num_words = num_words;
  model.coarse_centroids = std::move(coarse_centroids);
  model.coarse_word_offsets = std::move(coarse_word_offsets);
  model.word_centroids = std::move(word_centroids);
  *this = TrainedVocabulary();
}

std::vector<uint32_t> EvenWordShares(uint32_t num_words, uint32_t num_cells) {
  std::vector<uint32_t> shares(num_cells, 0);
  if (num_cells == 0) return shares;
  for (uint32_t c = 0; c < num_cells; ++c) {
    shares[c] = num_words / num_cells + (c < num_words % num_cells ? 1 : 0);
  }
  return shares;
}

StatusOr<TrainedVocabulary> TrainVocabulary(std::span<const uint8_t> descriptors, size_t count,
                                            const VocabularyTrainingOptions& options) {
  CPFLOC_RETURN_IF_ERROR(options.Validate());
  if (count == 0) return InvalidArgumentError("TrainVocabulary: no training descriptors");
  if (count > UINT32_MAX) {
    return InvalidArgumentError("TrainVocabulary: " + std::to_string(count) +
                                " descriptors; at most 2^32 - 1 supported (sample them first)");
  }
  if (descriptors.size() / kDim < count) {
    return InvalidArgumentError("TrainVocabulary: descriptor buffer holds " +
                                std::to_string(descriptors.size()) + " bytes; " +
                                std::to_string(count) + " descriptors need " +
                                std::to_string(count * kDim));
  }
  const int threads = index_internal::ResolveThreads(options.num_threads);

  // Uniform sample without replacement (selection sampling keeps index order: memory locality).
  std::vector<uint32_t> members;
  if (count <= options.max_training_descriptors) {
    members.resize(count);
    std::iota(members.begin(), members.end(), 0u);
  } else {
    std::mt19937_64 rng(index_internal::DeriveSeed(options.seed, 0));
    members.reserve(options.max_training_descriptors);
    size_t needed = options.max_training_descriptors;
    for (size_t i = 0; i < count && needed > 0; ++i) {
      if (index_internal::UniformIndex(rng, count - i) < needed) {
        members.push_back(static_cast<uint32_t>(i));
        --needed;
      }
    }
  }

  uint32_t num_coarse = options.num_coarse;
  if (num_coarse == 0) {
    num_coarse = static_cast<uint32_t>(std::lround(std::sqrt(static_cast<double>(options.num_words))));
    num_coarse = std::clamp<uint32_t>(num_coarse, 1, options.num_words);
  }

  // Level 1: coarse cells.
  index_internal::KMeansResult coarse;
  {
    Progress progress("vocabulary: coarse k-means (" + std::to_string(num_coarse) + " cells, " +
                          std::to_string(members.size()) + " descriptors)",
                      static_cast<uint64_t>(options.iterations));
    index_internal::KMeansSettings settings;
    settings.num_clusters = num_coarse;
    settings.max_iterations = options.iterations;
    settings.seed = index_internal::DeriveSeed(options.seed, 1);
    settings.num_threads = threads;
    settings.progress = &progress;
    settings.allow_simd = options.allow_simd;
    coarse = index_internal::RunKMeans(descriptors.data(), members, settings);
  }
  const uint32_t cells = coarse.num_clusters();

  // Members of each coarse cell, in sample order.
  std::vector<uint32_t> cell_offsets(cells + 1, 0);
  for (uint32_t c : coarse.assignment) ++cell_offsets[c + 1];
  for (uint32_t c = 0; c < cells; ++c) cell_offsets[c + 1] += cell_offsets[c];
  std::vector<uint32_t> cell_members(members.size());
  {
    std::vector<uint32_t> cursor(cell_offsets.begin(), cell_offsets.end() - 1);
    for (size_t i = 0; i < members.size(); ++i) {
      cell_members[cursor[coarse.assignment[i]]++] = members[i];
    }
  }

  // Level 2: words inside each cell, cells run in parallel (largest first for balance); each
  // cell's result depends only on its members and its seed.
  const std::vector<uint32_t> shares = EvenWordShares(options.num_words, cells);
  std::vector<index_internal::KMeansResult> fine(cells);
  std::vector<uint32_t> order(cells);
  std::iota(order.begin(), order.end(), 0u);
  std::stable_sort(order.begin(), order.end(), [&](uint32_t a, uint32_t b) {
    return cell_offsets[a + 1] - cell_offsets[a] > cell_offsets[b + 1] - cell_offsets[b];
  });
  {
    Progress progress("vocabulary: fine k-means (" + std::to_string(options.num_words) +
                          " words in " + std::to_string(cells) + " cells)",
                      cells);
    index_internal::ParallelFor(cells, threads, [&](size_t task, int) {
      const uint32_t c = order[task];
      const std::span<const uint32_t> cell(cell_members.data() + cell_offsets[c],
                                           cell_offsets[c + 1] - cell_offsets[c]);
      index_internal::KMeansSettings settings;
      // k-means++ never picks a point twice, so k is also capped by the distinct descriptors.
      settings.num_clusters = std::min<uint32_t>(shares[c], static_cast<uint32_t>(cell.size()));
      settings.max_iterations = options.iterations;
      settings.seed = index_internal::DeriveSeed(options.seed, 2 + static_cast<uint64_t>(c));
      settings.num_threads = 1;
      settings.allow_simd = options.allow_simd;
      fine[c] = index_internal::RunKMeans(descriptors.data(), cell, settings);
      progress.Advance();
    });
  }

  TrainedVocabulary vocabulary;
  vocabulary.coarse_centroids = std::move(coarse.centroids);
  vocabulary.coarse_word_offsets.assign(1, 0);
  for (uint32_t c = 0; c < cells; ++c) {
    vocabulary.word_centroids.insert(vocabulary.word_centroids.end(), fine[c].centroids.begin(),
                                     fine[c].centroids.end());
    vocabulary.coarse_word_offsets.push_back(vocabulary.coarse_word_offsets.back() +
                                             fine[c].num_clusters());
  }
  vocabulary.num_words = vocabulary.coarse_word_offsets.back();
  if (options.integer_centroids) {
    // Means of uint8 descriptors lie in [0, 255]; the clamp only guards the rounding.
    for (std::vector<float>* centroids : {&vocabulary.coarse_centroids, &vocabulary.word_centroids}) {
      for (float& v : *centroids) v = std::clamp(std::nearbyint(v), 0.0f, 255.0f);
    }
  }
  return vocabulary;
}

}  // namespace cpfloc
