#include "filtering/image_voting.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <random>

#include "matching/view_fixtures.h"

namespace cpfloc {
namespace {

using testing::VisibilityFixture;

Match Scored(uint32_t q, uint32_t p, double e) {
  Match m;
  m.query_index = q;
  m.point_id = p;
  m.score = e;
  m.updated_score = e;
  return m;
}

class ImageVotingTest : public ::testing::TestWithParam<bool> {};

TEST_P(ImageVotingTest, LocallyUniqueVotesMinimumVotesAndNormalisation) {
  // Points -> images: p0 {0,1}, p1 {0}, p2 {0,2}, p3 {1}, p4 {1,2}, p5 {3}.
  // |P^d| given: image 0 sees 9 points, image 1 sees 4, images 2 and 3 see 1.
  VisibilityFixture vis({{0, 1}, {0}, {0, 2}, {1}, {1, 2}, {3}}, 4, {9, 4, 1, 1},
                        /*use_uint16=*/GetParam());
  // alpha 0.8. q0 has two FC matches whose points image 0 sees (p0 E 1.0, p1 E 2.0): one vote
  // for image 0, carrying the better E = 2.0; image 1 sees only p0 and gets q0's E = 1.0.
  //   image 0: q0 (2.0) + q1 via p2 (1.5) + q7 via p1 (1.0) = 3 votes, 4.5 -> S = 4.5/sqrt(9) = 1.5
  //   image 1: q0 via p0 (1.0) + q2 via p3 (1.0) + q3 via p4 (0.9) = 3 votes, 2.9 -> 2.9/2 = 1.45
  //   image 2: q1 via p2, q3 via p4 = 2 votes -> dropped (< 3); q6 (E 0.5) is not FC.
  //   image 3: q4, q5 via p5 = 2 votes -> dropped.
  // Without local uniqueness image 0 would have 4 votes summing to 5.5.
  std::vector<Match> pool = {Scored(0, 0, 1.0), Scored(0, 1, 2.0), Scored(1, 2, 1.5),
                             Scored(2, 3, 1.0), Scored(3, 4, 0.9), Scored(4, 5, 3.0),
                             Scored(5, 5, 3.0), Scored(6, 2, 0.5), Scored(7, 1, 1.0)};
  VotingScratch scratch;
  std::vector<ImageVote> ranked;
  for (int round = 0; round < 2; ++round) {  // the scratch is left clean for the next query
    const VotingCounts counts = VoteForImages(pool, vis.view, 0.8, 3, scratch, ranked);
    EXPECT_EQ(counts.num_voting_matches, 8u);
    EXPECT_EQ(counts.num_images_voted, 4u);
    EXPECT_EQ(counts.num_images_ranked, 2u);
    ASSERT_EQ(ranked.size(), 2u);
    EXPECT_EQ(ranked[0].image_id, 0u);
    EXPECT_EQ(ranked[0].num_votes, 3u);
    EXPECT_DOUBLE_EQ(ranked[0].score, 1.5);
    EXPECT_EQ(ranked[1].image_id, 1u);
    EXPECT_EQ(ranked[1].num_votes, 3u);
    EXPECT_DOUBLE_EQ(ranked[1].score, 1.45);
  }
  // Order of the pool does not change the result (best match of q0 kept either way).
  std::swap(pool[0], pool[1]);
  VoteForImages(pool, vis.view, 0.8, 3, scratch, ranked);
  ASSERT_EQ(ranked.size(), 2u);
  EXPECT_DOUBLE_EQ(ranked[0].score, 1.5);
  // min_votes 2 keeps images 2 and 3: image 3 = (3 + 3) / 1 = 6, image 2 = (1.5 + 0.9) / 1 = 2.4.
  VoteForImages(pool, vis.view, 0.8, 2, scratch, ranked);
  ASSERT_EQ(ranked.size(), 4u);
  EXPECT_EQ(ranked[0].image_id, 3u);
  EXPECT_DOUBLE_EQ(ranked[0].score, 6.0);
  EXPECT_EQ(ranked[1].image_id, 2u);
  EXPECT_DOUBLE_EQ(ranked[1].score, 2.4);
}

// Issue 15: a pose prior's image filter. Only flagged images receive votes; the others are
// neither voted nor ranked, and the scratch stays clean for an unfiltered call after it.
TEST_P(ImageVotingTest, AllowedImagesFilterTheVotes) {
  VisibilityFixture vis({{0, 1}, {0}, {0, 2}, {1}, {1, 2}, {3}}, 4, {9, 4, 1, 1},
                        /*use_uint16=*/GetParam());
  const std::vector<Match> pool = {Scored(0, 0, 1.0), Scored(0, 1, 2.0), Scored(1, 2, 1.5),
                                   Scored(2, 3, 1.0), Scored(3, 4, 0.9), Scored(4, 5, 3.0),
                                   Scored(5, 5, 3.0), Scored(6, 2, 0.5), Scored(7, 1, 1.0)};
  VotingScratch scratch;
  std::vector<ImageVote> ranked;
  const std::vector<uint8_t> only_1_and_3 = {0, 1, 0, 1};
  const VotingCounts counts = VoteForImages(pool, vis.view, 0.8, 2, scratch, ranked, only_1_and_3);
  EXPECT_EQ(counts.num_images_voted, 2u);
  ASSERT_EQ(ranked.size(), 2u);
  EXPECT_EQ(ranked[0].image_id, 3u);  // (3 + 3) / 1
  EXPECT_DOUBLE_EQ(ranked[0].score, 6.0);
  EXPECT_EQ(ranked[1].image_id, 1u);  // q0 via p0, q2 via p3, q3 via p4: 2.9 / 2
  EXPECT_DOUBLE_EQ(ranked[1].score, 1.45);
  // Too short a filter allows nothing; no filter is the paper's voting again.
  EXPECT_EQ(VoteForImages(pool, vis.view, 0.8, 2, scratch, ranked, std::vector<uint8_t>{1, 1}).num_images_voted, 0u);
  EXPECT_EQ(VoteForImages(pool, vis.view, 0.8, 2, scratch, ranked).num_images_voted, 4u);
  EXPECT_EQ(ranked.size(), 4u);
}

INSTANTIATE_TEST_SUITE_P(ImageIdWidth, ImageVotingTest, ::testing::Bool());

// A pool grouped by query (matching's order: only each descriptor's matches are sorted) and the
// same pool shuffled (everything sorted) give the same votes.
TEST(VoteForImages, PoolOrderDoesNotChangeTheVotes) {
  std::mt19937 rng(4);
  std::vector<std::vector<uint32_t>> point_images(300);
  for (auto& images : point_images) {
    for (uint32_t k = 0, n = rng() % 4; k < n; ++k) images.push_back(rng() % 12);
  }
  const VisibilityFixture vis(point_images, 12);
  std::vector<Match> grouped;
  for (uint32_t q = 0; q < 200; ++q) {
    for (uint32_t k = 0, n = 1 + rng() % 4; k < n; ++k) {
      // Few score levels, so that ties fall to the point id.
      grouped.push_back(Scored(q, rng() % 300, 0.8 + 0.05 * (rng() % 4)));
    }
  }
  std::vector<Match> shuffled = grouped;
  std::shuffle(shuffled.begin(), shuffled.end(), rng);
  VotingScratch scratch;
  std::vector<ImageVote> a, b;
  const VotingCounts ca = VoteForImages(grouped, vis.view, 0.8, 1, scratch, a);
  const VotingCounts cb = VoteForImages(shuffled, vis.view, 0.8, 1, scratch, b);
  ASSERT_GT(a.size(), 5u);
  EXPECT_EQ(ca.num_images_voted, cb.num_images_voted);
  ASSERT_EQ(a.size(), b.size());
  for (size_t r = 0; r < a.size(); ++r) {
    EXPECT_EQ(a[r].image_id, b[r].image_id) << r;
    EXPECT_EQ(a[r].num_votes, b[r].num_votes) << r;
    EXPECT_DOUBLE_EQ(a[r].score, b[r].score) << r;
    EXPECT_DOUBLE_EQ(a[r].mean_hamming_distance, b[r].mean_hamming_distance) << r;
  }
}

TEST(VoteForImages, SqrtNormalisationAndTiesByImageId) {
  // Images 0, 1, 2 each see points p0..p2 (one query each, E 1.0): sum 3 for every image.
  // |P^d| = 16, 1, 1: S = 3/4 = 0.75, 3, 3. Images 1 and 2 tie: lower id first.
  VisibilityFixture vis({{0, 1, 2}, {0, 1, 2}, {0, 1, 2}}, 3, {16, 1, 1});
  std::vector<Match> pool = {Scored(0, 0, 1.0), Scored(1, 1, 1.0), Scored(2, 2, 1.0)};
  VotingScratch scratch;
  std::vector<ImageVote> ranked;
  VoteForImages(pool, vis.view, 0.8, 3, scratch, ranked);
  ASSERT_EQ(ranked.size(), 3u);
  EXPECT_EQ(ranked[0].image_id, 1u);
  EXPECT_EQ(ranked[1].image_id, 2u);
  EXPECT_DOUBLE_EQ(ranked[1].score, 3.0);
  EXPECT_EQ(ranked[2].image_id, 0u);
  EXPECT_DOUBLE_EQ(ranked[2].score, 0.75);
}

TEST(VoteForImages, ExactlyAlphaVotesAndEmptyPool) {
  VisibilityFixture vis({{0}, {0}, {0}}, 1);
  std::vector<Match> pool = {Scored(0, 0, 0.8), Scored(1, 1, 0.8), Scored(2, 2, 0.79)};
  VotingScratch scratch;
  std::vector<ImageVote> ranked;
  // E >= alpha votes: two votes only, image dropped.
  VotingCounts counts = VoteForImages(pool, vis.view, 0.8, 3, scratch, ranked);
  EXPECT_EQ(counts.num_voting_matches, 2u);
  EXPECT_TRUE(ranked.empty());
  counts = VoteForImages({}, vis.view, 0.8, 3, scratch, ranked);
  EXPECT_EQ(counts.num_images_voted, 0u);
  EXPECT_TRUE(ranked.empty());
}

}  // namespace
}  // namespace cpfloc
