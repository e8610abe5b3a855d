#include "filtering/visibility_selection.h"

#include <algorithm>
#include <limits>

#include "filtering/visibility_prefetch.h"

namespace cpfloc {
namespace {
constexpr uint32_t kUnranked = std::numeric_limits<uint32_t>::max();
}  // namespace

void SelectVisibilityMatches(std::span<const Match> pool, const VisibilityView& visibility,
                             std::span<const ImageVote> ranked_images, uint32_t top_k,
                             uint32_t top_k1, double image_distance_threshold,
                             VisibilityScratch& scratch, VisibilitySelection& selection,
                             bool prefetch, const MatchVisibility* gathered) {
  top_k1 = std::max(top_k1, top_k);
  const size_t num_k = std::min<size_t>(top_k, ranked_images.size());
  const size_t num_k1 = std::min<size_t>(top_k1, ranked_images.size());
  const auto skipped = [&](size_t rank) {
    return image_distance_threshold > 0 && rank < num_k &&
           ranked_images[rank].mean_hamming_distance > image_distance_threshold;
  };
  selection.top_k_images.clear();
  selection.num_top_k_skipped = 0;
  for (size_t r = 0; r < num_k; ++r) {
    if (skipped(r)) ++selection.num_top_k_skipped;
    else selection.top_k_images.push_back(ranked_images[r]);
  }
  selection.top_k1_images.assign(ranked_images.begin(), ranked_images.begin() + num_k1);
  selection.confident.clear();
  selection.pool.clear();
  if (num_k1 == 0) return;

  const uint32_t num_images = visibility.num_images;
  if (scratch.image_rank.size() != num_images) scratch.image_rank.assign(num_images, kUnranked);
  for (size_t r = 0; r < num_k1; ++r) {
    const uint32_t image = ranked_images[r].image_id;
    // A skipped top-k image ranks as the first image after d(k): in the pool, not in VC.
    if (image < num_images) scratch.image_rank[image] = static_cast<uint32_t>(skipped(r) ? num_k : r);
  }

  for (size_t i = 0; i < pool.size(); ++i) {
    if (prefetch && gathered == nullptr) {
      if (i + kVisibilityOffsetsAhead < pool.size()) {
        PrefetchVisibilityOffsets(visibility, pool[i + kVisibilityOffsetsAhead].point_id);
      }
      if (i + kVisibilityIdsAhead < pool.size()) PrefetchVisibilityIds(visibility, pool[i + kVisibilityIdsAhead].point_id);
    }
    uint32_t best_rank = kUnranked;
    const auto rank = [&](uint32_t image) {
      if (image < num_images) best_rank = std::min(best_rank, scratch.image_rank[image]);
    };
    if (gathered != nullptr) {
      gathered->ForEachImage(i, rank);
    } else if (pool[i].point_id < visibility.num_points) {
      visibility.ForEachImage(pool[i].point_id, rank);
    }
    if (best_rank == kUnranked) continue;
    selection.pool.push_back(static_cast<uint32_t>(i));
    if (best_rank < num_k) selection.confident.push_back(static_cast<uint32_t>(i));
  }

  for (size_t r = 0; r < num_k1; ++r) {
    const uint32_t image = ranked_images[r].image_id;
    if (image < num_images) scratch.image_rank[image] = kUnranked;
  }
}

}  // namespace cpfloc
