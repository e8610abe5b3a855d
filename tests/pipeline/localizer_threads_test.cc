// One Localizer shared by several threads gives the single-thread results exactly (RANSAC is
// deterministic per seed; scratch buffers are per thread).
#include <gtest/gtest.h>

#include <atomic>
#include <thread>

#include "pipeline/castle_test_data.h"

namespace cpfloc::testing {
namespace {

bool SameResult(const LocalizationResult& a, const LocalizationResult& b) {
  return a.success == b.success && a.num_inliers == b.num_inliers &&
         a.cam_from_world_rotation.coeffs() == b.cam_from_world_rotation.coeffs() &&
         a.cam_from_world_translation == b.cam_from_world_translation &&
         a.focal_length == b.focal_length && a.inlier_query_indices == b.inlier_query_indices &&
         a.inlier_point_ids == b.inlier_point_ids &&
         a.cascade.num_selected == b.cascade.num_selected &&
         a.pose.num_geometry_filtered == b.pose.num_geometry_filtered;
}

TEST_F(CastleTest, FourThreadsSharingOneLocalizerReproduceTheSingleThreadResults) {
  // Both focal modes, so that each thread's scratch is reused across differently shaped work.
  LocalizerOptions known = localizer_->options();
  known.focal_mode = FocalMode::kKnown;
  LocalizerOptions unknown = localizer_->options();
  unknown.focal_mode = FocalMode::kUnknown;
  const std::vector<LocalizationResult> expected_known = LocalizeAll(*localizer_, queries_, known);
  const std::vector<LocalizationResult> expected_unknown =
      LocalizeAll(*localizer_, queries_, unknown);
  for (const auto& r : expected_known) ASSERT_TRUE(r.success) << r.failure_reason;
  for (const auto& r : expected_unknown) ASSERT_TRUE(r.success) << r.failure_reason;

  constexpr int kThreads = 4;
  constexpr int kRounds = 3;
  std::atomic<int> mismatches{0};
  std::atomic<int> errors{0};
  std::atomic<int> done{0};
  std::vector<std::thread> threads;
  for (int t = 0; t < kThreads; ++t) {
    threads.emplace_back([&, t] {
      for (int round = 0; round < kRounds; ++round) {
        for (size_t k = 0; k < queries_.size(); ++k) {
          // Each thread walks the queries from a different start, so different queries run
          // at the same time.
          const size_t i = (k + static_cast<size_t>(t)) % queries_.size();
          const bool use_known = (i + round + t) % 2 == 0;
          const auto result =
              localizer_->Localize(queries_[i].query.view(), use_known ? known : unknown);
          if (!result.ok()) {
            ++errors;
            continue;
          }
          const auto& expected = use_known ? expected_known[i] : expected_unknown[i];
          if (!SameResult(*result, expected)) ++mismatches;
          ++done;
        }
      }
    });
  }
  for (auto& thread : threads) thread.join();
  EXPECT_EQ(errors.load(), 0);
  EXPECT_EQ(mismatches.load(), 0);
  EXPECT_EQ(done.load(), kThreads * kRounds * static_cast<int>(queries_.size()));
}

// Same query twice on one thread, with another query in between: scratch reuse leaves no trace.
TEST_F(CastleTest, RepeatedLocalizationOnOneThreadIsDeterministic) {
  const auto first = LocalizeAll(*localizer_, queries_, localizer_->options());
  const auto second = LocalizeAll(*localizer_, queries_, localizer_->options());
  ASSERT_EQ(first.size(), second.size());
  for (size_t i = 0; i < first.size(); ++i) {
    EXPECT_TRUE(SameResult(first[i], second[i])) << queries_[i].entry.name;
  }
}

// intra_query_threads splits one query's quantization, embedding and matching over threads: the
// results (pose, inliers, cascade counts) are the single-thread ones, in both focal modes, and
// the speed-only switches (per-descriptor scan, portable kernel, no prefetch, no gather, the
// other quantizer searches) change nothing either.
TEST_F(CastleTest, IntraQueryThreadsAndMatchingSwitchesReproduceTheDefaultResults) {
  for (const FocalMode mode : {FocalMode::kKnown, FocalMode::kUnknown}) {
    LocalizerOptions base = localizer_->options();
    base.focal_mode = mode;
    const std::vector<LocalizationResult> expected = LocalizeAll(*localizer_, queries_, base);
    for (const auto& r : expected) ASSERT_TRUE(r.success) << r.failure_reason;
    std::vector<LocalizerOptions> variants;
    for (const uint32_t threads : {2u, 3u}) {
      variants.push_back(base);
      variants.back().intra_query_threads = threads;
    }
    variants.push_back(base);
    variants.back().cascade.grouped_matching = false;
    variants.push_back(base);
    variants.back().cascade.matching_simd = false;
    variants.push_back(base);
    variants.back().cascade.visibility_prefetch = false;
    // The graph read per match instead of the gathered lists (whose point order is kept from
    // the ratio test's sort).
    variants.push_back(base);
    variants.back().cascade.gather_visibility = false;
    for (const uint32_t search : {0u, 1u, 2u}) {  // the default is 3
      variants.push_back(base);
      variants.back().quantizer_search = search;
    }
    for (size_t v = 0; v < variants.size(); ++v) {
      const auto got = LocalizeAll(*localizer_, queries_, variants[v]);
      ASSERT_EQ(got.size(), expected.size());
      for (size_t i = 0; i < got.size(); ++i) {
        EXPECT_TRUE(SameResult(got[i], expected[i])) << "variant " << v << ", " << queries_[i].entry.name;
        EXPECT_EQ(got[i].cascade.num_matches, expected[i].cascade.num_matches);
        EXPECT_EQ(got[i].cascade.num_visibility_pool, expected[i].cascade.num_visibility_pool);
      }
    }
  }
  LocalizerOptions bad = localizer_->options();
  bad.intra_query_threads = 0;
  const auto status = bad.Validate();
  EXPECT_FALSE(status.ok());
  EXPECT_NE(status.message().find("intra_query_threads is 0"), std::string::npos) << status.message();
}

}  // namespace
}  // namespace cpfloc::testing
