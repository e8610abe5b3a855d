#include "comparison/query_degradation.h"

#include <map>
#include <set>

#include <gtest/gtest.h>

namespace cpfloc {
namespace {

// A query whose descriptor i is all (i % 200) + 1 and whose keypoint i is (i, 2i) + 0.5: every
// output row can be traced back to its input row.
Query NumberedQuery(size_t n) {
  Query q;
  q.image_width = 4000;
  q.image_height = 8000;
  for (size_t i = 0; i < n; ++i) {
    q.keypoints_xy.push_back(static_cast<float>(i) + 0.5f);
    q.keypoints_xy.push_back(static_cast<float>(2 * i) + 0.5f);
    q.descriptors.insert(q.descriptors.end(), 128, static_cast<uint8_t>(i % 200 + 1));
  }
  q.intrinsics = QueryIntrinsics{0, {3000.0, 2000.0, 4000.0}};
  return q;
}

// Real descriptors: each row holds 128 copies of 230 + its index.
synth::DescriptorSource Distractors() {
  std::vector<uint8_t> rows;
  for (int r = 0; r < 5; ++r) rows.insert(rows.end(), 128, static_cast<uint8_t>(230 + r));
  return synth::DescriptorSource(std::move(rows), 3);
}

TEST(QueryDegradationTest, KeepsTheRequestedShareOfOriginalPairs) {
  const Query query = NumberedQuery(1000);
  QueryDegradation degradation;
  degradation.keep_fraction = 0.25;
  auto degraded = DegradeQuery(query, degradation, nullptr, 7);
  ASSERT_TRUE(degraded.ok()) << degraded.status().ToString();
  ASSERT_EQ(degraded->keypoints_xy.size(), 2u * 250);
  ASSERT_EQ(degraded->descriptors.size(), 128u * 250);
  EXPECT_EQ(degraded->image_width, query.image_width);
  ASSERT_TRUE(degraded->intrinsics.has_value());
  EXPECT_EQ(degraded->intrinsics->params, query.intrinsics->params);
  std::set<size_t> sources;
  for (size_t j = 0; j < 250; ++j) {
    const size_t i = static_cast<size_t>(degraded->keypoints_xy[2 * j]);  // the keypoint's row
    EXPECT_FLOAT_EQ(degraded->keypoints_xy[2 * j + 1], 2.0f * i + 0.5f);
    EXPECT_EQ(degraded->descriptors[128 * j], i % 200 + 1) << "keypoint and descriptor separated";
    EXPECT_EQ(degraded->descriptors[128 * j + 127], i % 200 + 1);
    sources.insert(i);
  }
  EXPECT_EQ(sources.size(), 250u);  // no keypoint twice
  // Spread over the whole query, not its first rows.
  EXPECT_GT(*sources.rbegin(), 900u);
  EXPECT_LT(*sources.begin(), 100u);
}

TEST(QueryDegradationTest, AddsDistractorsWithRealDescriptorsInsideTheImage) {
  const Query query = NumberedQuery(400);
  const synth::DescriptorSource distractors = Distractors();
  QueryDegradation degradation;
  degradation.added_per_keypoint = 2.5;
  auto degraded = DegradeQuery(query, degradation, &distractors, 0);
  ASSERT_TRUE(degraded.ok()) << degraded.status().ToString();
  const size_t total = degraded->keypoints_xy.size() / 2;
  ASSERT_EQ(total, 400u + 1000u);
  size_t original = 0, added = 0, added_in_first_half = 0;
  std::map<uint8_t, size_t> distractor_rows;
  for (size_t j = 0; j < total; ++j) {
    const uint8_t d = degraded->descriptors[128 * j];
    if (d >= 230) {
      ++added;
      ++distractor_rows[d];
      added_in_first_half += j < total / 2;
      for (int k = 0; k < 128; ++k) ASSERT_EQ(degraded->descriptors[128 * j + k], d);
      EXPECT_GT(degraded->keypoints_xy[2 * j], 0.0f);
      EXPECT_LT(degraded->keypoints_xy[2 * j], 4000.0f);
      EXPECT_GT(degraded->keypoints_xy[2 * j + 1], 0.0f);
      EXPECT_LT(degraded->keypoints_xy[2 * j + 1], 8000.0f);
    } else {
      ++original;
    }
  }
  EXPECT_EQ(original, 400u);
  EXPECT_EQ(added, 1000u);
  EXPECT_EQ(distractor_rows.size(), 5u);  // drawn from every real row
  // Interleaved with the kept keypoints, not appended.
  EXPECT_GT(added_in_first_half, 350u);
  EXPECT_LT(added_in_first_half, 650u);
}

// Both at once (cpfloc methods --keep-fraction with --degrade added_per_keypoint): the distractors
// are counted on the original query, so the share of true keypoints falls with both knobs.
TEST(QueryDegradationTest, KeepAndAddTogetherCountDistractorsOnTheOriginalQuery) {
  const Query query = NumberedQuery(1000);
  const synth::DescriptorSource distractors = Distractors();
  QueryDegradation degradation;
  degradation.keep_fraction = 0.1;
  degradation.added_per_keypoint = 4.0;
  auto degraded = DegradeQuery(query, degradation, &distractors, 3);
  ASSERT_TRUE(degraded.ok()) << degraded.status().ToString();
  size_t original = 0, added = 0;
  for (size_t j = 0; j < degraded->keypoints_xy.size() / 2; ++j) {
    (degraded->descriptors[128 * j] >= 230 ? added : original) += 1;
  }
  EXPECT_EQ(original, 100u);
  EXPECT_EQ(added, 4000u);
}

TEST(QueryDegradationTest, DeterministicPerSeedAndQuery) {
  const Query query = NumberedQuery(300);
  const synth::DescriptorSource distractors = Distractors();
  QueryDegradation degradation;
  degradation.keep_fraction = 0.5;
  degradation.added_per_keypoint = 1.0;
  auto a = DegradeQuery(query, degradation, &distractors, 3);
  auto b = DegradeQuery(query, degradation, &distractors, 3);
  auto other_query = DegradeQuery(query, degradation, &distractors, 4);
  degradation.seed = 2;
  auto other_seed = DegradeQuery(query, degradation, &distractors, 3);
  ASSERT_TRUE(a.ok() && b.ok() && other_query.ok() && other_seed.ok());
  EXPECT_EQ(a->keypoints_xy, b->keypoints_xy);
  EXPECT_EQ(a->descriptors, b->descriptors);
  EXPECT_NE(a->keypoints_xy, other_query->keypoints_xy);
  EXPECT_NE(a->keypoints_xy, other_seed->keypoints_xy);
}

TEST(QueryDegradationTest, RejectsBadOptionsAndMissingDistractors) {
  const Query query = NumberedQuery(10);
  QueryDegradation degradation;
  degradation.keep_fraction = 0.0;
  auto zero = DegradeQuery(query, degradation, nullptr, 0);
  ASSERT_FALSE(zero.ok());
  EXPECT_NE(zero.status().message().find("keep_fraction"), std::string::npos);
  degradation.keep_fraction = 1.0;
  degradation.added_per_keypoint = -1.0;
  EXPECT_FALSE(DegradeQuery(query, degradation, nullptr, 0).ok());
  degradation.added_per_keypoint = 1.0;
  auto no_source = DegradeQuery(query, degradation, nullptr, 0);
  ASSERT_FALSE(no_source.ok());
  EXPECT_NE(no_source.status().message().find("distractor"), std::string::npos);
  const synth::DescriptorSource generated;  // no real descriptors
  EXPECT_FALSE(DegradeQuery(query, degradation, &generated, 0).ok());
  // A tiny share still keeps one keypoint.
  degradation.added_per_keypoint = 0.0;
  degradation.keep_fraction = 0.01;
  auto one = DegradeQuery(query, degradation, nullptr, 0);
  ASSERT_TRUE(one.ok());
  EXPECT_EQ(one->keypoints_xy.size(), 2u);
}

}  // namespace
}  // namespace cpfloc
