#include "filtering/image_voting.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "filtering/feature_scoring.h"
#include "filtering/visibility_prefetch.h"

namespace cpfloc {
namespace {
constexpr uint32_t kNoQuery = std::numeric_limits<uint32_t>::max();
}  // namespace

VotingCounts VoteForImages(std::span<const Match> pool, const VisibilityView& visibility,
                           double confidence_threshold, uint32_t min_votes,
                           VotingScratch& scratch, std::vector<ImageVote>& ranked_images,
                           std::span<const uint8_t> allowed_images, bool prefetch,
                           const MatchVisibility* gathered) {
  ranked_images.clear();
  VotingCounts counts;

  scratch.order.clear();
  for (size_t i = 0; i < pool.size(); ++i) {
    if (IsFeatureConfident(pool[i], confidence_threshold)) {
      scratch.order.push_back(static_cast<uint32_t>(i));
    }
  }
  counts.num_voting_matches = scratch.order.size();
  // Grouped by query descriptor, best match first: "already voted for d" is then a comparison
  // with the last voter of d, and the vote that stays is the best one. The pool normally comes
  // grouped by query already (matching's order); then only each descriptor's few matches are
  // sorted, which is the same order as sorting everything.
  const auto before = [&](uint32_t a, uint32_t b) {
    const Match& x = pool[a];
    const Match& y = pool[b];
    if (x.query_index != y.query_index) return x.query_index < y.query_index;
    if (x.score != y.score) return x.score > y.score;
    return x.point_id < y.point_id;
  };
  const auto by_query = [&](uint32_t a, uint32_t b) { return pool[a].query_index < pool[b].query_index; };
  if (std::is_sorted(scratch.order.begin(), scratch.order.end(), by_query)) {
    for (auto run = scratch.order.begin(); run != scratch.order.end();) {
      auto run_end = run + 1;
      while (run_end != scratch.order.end() && pool[*run_end].query_index == pool[*run].query_index) ++run_end;
      if (run_end - run > 1) std::sort(run, run_end, before);
      run = run_end;
    }
  } else {
    std::sort(scratch.order.begin(), scratch.order.end(), before);
  }

  const uint32_t num_images = visibility.num_images;
  if (scratch.image_num_votes.size() != num_images) {
    scratch.image_num_votes.assign(num_images, 0);
    scratch.image_score_sums.assign(num_images, 0.0);
    scratch.image_distance_sums.assign(num_images, 0);
    scratch.image_last_query.assign(num_images, kNoQuery);
  }
  scratch.touched_images.clear();

  const bool filtered = !allowed_images.empty();
  if (filtered && allowed_images.size() < num_images) {
    allowed_images = {};  // too short a filter (the Localizer sizes it to the model): no image
  }
  const size_t num_order = scratch.order.size();
  for (size_t j = 0; j < num_order; ++j) {
    if (prefetch && gathered == nullptr) {
      if (j + kVisibilityOffsetsAhead < num_order) {
        PrefetchVisibilityOffsets(visibility, pool[scratch.order[j + kVisibilityOffsetsAhead]].point_id);
      }
      if (j + kVisibilityIdsAhead < num_order) {
        PrefetchVisibilityIds(visibility, pool[scratch.order[j + kVisibilityIdsAhead]].point_id);
      }
    }
    const Match& m = pool[scratch.order[j]];
    const auto vote = [&](uint32_t image) {
      if (image >= num_images || scratch.image_last_query[image] == m.query_index) return;
      if (filtered && (allowed_images.empty() || allowed_images[image] == 0)) return;
      scratch.image_last_query[image] = m.query_index;
      if (scratch.image_num_votes[image] == 0) scratch.touched_images.push_back(image);
      scratch.image_num_votes[image] += 1;
      scratch.image_score_sums[image] += m.score;
      scratch.image_distance_sums[image] += m.hamming_distance;
    };
    if (gathered != nullptr) {
      gathered->ForEachImage(scratch.order[j], vote);
    } else if (m.point_id < visibility.num_points) {
      visibility.ForEachImage(m.point_id, vote);
    }
  }
  counts.num_images_voted = scratch.touched_images.size();

  for (uint32_t image : scratch.touched_images) {
    const uint32_t votes = scratch.image_num_votes[image];
    if (votes >= min_votes) {
      const uint32_t seen =
          image < visibility.image_num_points.size() ? visibility.image_num_points[image] : 0;
      const double norm = std::sqrt(static_cast<double>(std::max<uint32_t>(seen, 1)));
      ranked_images.push_back({image, votes, scratch.image_score_sums[image] / norm,
                               static_cast<double>(scratch.image_distance_sums[image]) / votes});
    }
    scratch.image_num_votes[image] = 0;
    scratch.image_score_sums[image] = 0.0;
    scratch.image_distance_sums[image] = 0;
    scratch.image_last_query[image] = kNoQuery;
  }
  counts.num_images_ranked = ranked_images.size();
  std::sort(ranked_images.begin(), ranked_images.end(), [](const ImageVote& a, const ImageVote& b) {
    return a.score != b.score ? a.score > b.score : a.image_id < b.image_id;
  });
  return counts;
}

}  // namespace cpfloc
