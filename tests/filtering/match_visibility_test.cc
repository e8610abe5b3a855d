// MatchVisibility: the pool's lists gathered in point order equal the graph's, match by match,
// and voting, the visibility selection and the two-step selection give the same result with them.
#include "filtering/match_visibility.h"

#include <gtest/gtest.h>

#include <random>
#include <vector>

#include "filtering/image_voting.h"
#include "filtering/two_step_selection.h"
#include "filtering/visibility_selection.h"
#include "matching/point_order.h"
#include "matching/view_fixtures.h"

namespace cpfloc {
namespace {

std::vector<uint32_t> Images(const MatchVisibility& gathered, size_t match) {
  std::vector<uint32_t> images;
  gathered.ForEachImage(match, [&](uint32_t image) { images.push_back(image); });
  return images;
}

std::vector<uint32_t> Images(const VisibilityView& visibility, uint32_t point) {
  std::vector<uint32_t> images;
  if (point < visibility.num_points) visibility.ForEachImage(point, [&](uint32_t image) { images.push_back(image); });
  return images;
}

// A random graph of `num_points` points over 40 images and a pool of random matches (repeated
// points, some ids beyond the model), uint16 or uint32 image ids.
struct RandomScene {
  std::unique_ptr<testing::VisibilityFixture> visibility;
  std::vector<Match> pool;
  RandomScene(uint32_t num_points, size_t pool_size, bool uint16, uint64_t seed) {
    std::mt19937_64 rng(seed);
    std::vector<std::vector<uint32_t>> point_images(num_points);
    for (auto& images : point_images) {
      const uint32_t track = rng() % 6;
      for (uint32_t k = 0; k < track; ++k) images.push_back(static_cast<uint32_t>(rng() % 40));
    }
    visibility = std::make_unique<testing::VisibilityFixture>(point_images, 40, std::vector<uint32_t>{}, uint16);
    for (size_t i = 0; i < pool_size; ++i) {
      Match m = testing::MatchAt(static_cast<uint32_t>(i / 3), static_cast<uint32_t>(rng() % (num_points + 50)),
                                 static_cast<uint32_t>(rng() % 20));
      m.score = m.updated_score = (rng() % 1000) / 1000.0;
      pool.push_back(m);
    }
  }
};

TEST(MatchVisibilityTest, GatheredListsAreTheGraphsForEveryMatch) {
  // Ids below 2,048 (1,900 points + 50 beyond) take one radix pass, 5 M points two. The lists
  // are written by match index, so the sort decides only the read order: this checks that every
  // pass count gathers the right lists, not the order itself.
  for (const uint32_t num_points : {1900u, 5000000u}) {
    for (const bool uint16 : {true, false}) {
      const RandomScene scene(num_points, 4000, uint16, num_points + uint16);
      MatchVisibility gathered;
      gathered.Gather(scene.pool, scene.visibility->view);
      ASSERT_EQ(gathered.num_matches(), scene.pool.size());
      for (size_t i = 0; i < scene.pool.size(); ++i) {
        ASSERT_EQ(Images(gathered, i), Images(scene.visibility->view, scene.pool[i].point_id))
            << "match " << i << " point " << scene.pool[i].point_id;
      }
      // With the keys handed in (sorted beforehand, as the cascade keeps the ratio test's): the
      // same lists; keys of another size are ignored (sorted here).
      std::vector<uint64_t> keys, buffer;
      SortMatchesByPoint(scene.pool, &keys, &buffer);
      for (const size_t key_count : {keys.size(), keys.size() - 1}) {
        MatchVisibility given;
        given.Gather(scene.pool, scene.visibility->view, std::span(keys).first(key_count));
        ASSERT_EQ(given.num_matches(), scene.pool.size());
        for (size_t i = 0; i < scene.pool.size(); ++i) {
          ASSERT_EQ(Images(given, i), Images(gathered, i)) << "match " << i << " keys " << key_count;
        }
      }
      gathered.Gather({}, scene.visibility->view);  // an empty pool
      EXPECT_EQ(gathered.num_matches(), 0u);
    }
  }
}

TEST(MatchVisibilityTest, FilteringStagesGiveTheSameResultWithTheGatheredLists) {
  const RandomScene scene(20000, 3000, true, 3);
  const VisibilityView& view = scene.visibility->view;
  MatchVisibility gathered;
  gathered.Gather(scene.pool, view);
  VotingScratch voting;
  std::vector<ImageVote> ranked_graph, ranked_gathered;
  const VotingCounts a = VoteForImages(scene.pool, view, 0.5, 2, voting, ranked_graph);
  const VotingCounts b = VoteForImages(scene.pool, view, 0.5, 2, voting, ranked_gathered, {}, true, &gathered);
  ASSERT_GT(ranked_graph.size(), 5u);
  EXPECT_EQ(a.num_images_voted, b.num_images_voted);
  ASSERT_EQ(ranked_graph.size(), ranked_gathered.size());
  for (size_t r = 0; r < ranked_graph.size(); ++r) {
    EXPECT_EQ(ranked_graph[r].image_id, ranked_gathered[r].image_id);
    EXPECT_EQ(ranked_graph[r].num_votes, ranked_gathered[r].num_votes);
    EXPECT_EQ(ranked_graph[r].score, ranked_gathered[r].score);
  }
  VisibilityScratch visibility_scratch;
  VisibilitySelection graph, with_gathered;
  SelectVisibilityMatches(scene.pool, view, ranked_graph, 5, 10, 0.0, visibility_scratch, graph);
  SelectVisibilityMatches(scene.pool, view, ranked_graph, 5, 10, 0.0, visibility_scratch, with_gathered,
                          true, &gathered);
  ASSERT_GT(graph.pool.size(), 100u);
  EXPECT_EQ(graph.pool, with_gathered.pool);
  EXPECT_EQ(graph.confident, with_gathered.confident);
  std::vector<Match> pool_a = scene.pool, pool_b = scene.pool;
  TwoStepScratch two_step;
  TwoStepSelection step_a, step_b;
  SelectTwoStep(pool_a, view, graph.top_k_images, graph.confident, 0.5, two_step, step_a);
  SelectTwoStep(pool_b, view, graph.top_k_images, graph.confident, 0.5, two_step, step_b, &gathered);
  ASSERT_GT(step_a.vnfc.size(), 10u);
  EXPECT_EQ(step_a.vfc, step_b.vfc);
  EXPECT_EQ(step_a.vfc_inferred, step_b.vfc_inferred);
  for (size_t i = 0; i < pool_a.size(); ++i) ASSERT_EQ(pool_a[i].updated_score, pool_b[i].updated_score) << i;
}

}  // namespace
}  // namespace cpfloc
