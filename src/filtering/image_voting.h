// METHOD.md step 5 / paper Eq. 6: locally-unique voting of FC matches for database images,
//   S(d) = sum_{m in M^d_FC} E(m) / sqrt(|P^d|).
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "filtering/match_visibility.h"
#include "matching/match.h"
#include "model/views.h"

namespace cpfloc {

struct ImageVote {
  uint32_t image_id = 0;
  uint32_t num_votes = 0;  // |M^d_FC|
  double score = 0;        // S(d)
  double mean_hamming_distance = 0;  // mean h of its votes (the authors' image distance rule)
};

// Per-thread buffers; the per-image arrays are sized once to the model's image count and are left
// zeroed after each call, so a call costs O(votes), not O(images).
struct VotingScratch {
  std::vector<uint32_t> order;
  std::vector<uint32_t> image_num_votes;
  std::vector<double> image_score_sums;
  std::vector<uint32_t> image_distance_sums;
  std::vector<uint32_t> image_last_query;
  std::vector<uint32_t> touched_images;
};

struct VotingCounts {
  size_t num_voting_matches = 0;  // |FC|
  size_t num_images_voted = 0;    // images receiving at least one vote
  size_t num_images_ranked = 0;   // images with >= min_votes votes
};

// Every FC match (E >= confidence_threshold) votes for each image observing its point. Locally
// unique: a query descriptor votes at most once per image. When one descriptor has several FC
// matches whose points an image sees, the vote kept is its best-scored match (highest E, then
// lowest point id): the paper keeps the "first" such match and leaves the order open; the best one
// makes the result independent of match order. Images with fewer than min_votes votes are dropped.
// |P^d| = 0 (malformed model) is treated as 1. `ranked_images` (cleared first) is sorted by S(d)
// descending, ties by image id ascending. `allowed_images` (beyond the paper, issue 15: a pose
// prior): when non-empty, one flag per image; only images flagged non-zero receive votes, so the
// later stages (top-k, visibility, two-step) consider only them. Empty: every image (the paper).
// `prefetch` (speed only, same result): prefetch the visibility lists of the matches a few votes
// ahead (filtering/visibility_prefetch.h). `gathered` (speed only, same result): the pool's lists
// gathered once (MatchVisibility::Gather on this pool), read instead of the graph.
VotingCounts VoteForImages(std::span<const Match> pool, const VisibilityView& visibility,
                           double confidence_threshold, uint32_t min_votes,
                           VotingScratch& scratch, std::vector<ImageVote>& ranked_images,
                           std::span<const uint8_t> allowed_images = {}, bool prefetch = true,
                           const MatchVisibility* gathered = nullptr);

}  // namespace cpfloc
