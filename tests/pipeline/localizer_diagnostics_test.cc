// The per-stage counts of every castle query are consistent with the cascade's definitions, and
// the JSON form carries them.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "pipeline/castle_test_data.h"
#include "pipeline/result_json.h"

namespace cpfloc::testing {
namespace {

void ExpectConsistentCounts(const std::string& name, const LocalizationResult& r,
                            const Query& query, const LocalizerOptions& options,
                            const Model& model) {
  SCOPED_TRACE(name);
  const CascadeDiagnostics& c = r.cascade;
  const PoseDiagnostics& p = r.pose;
  EXPECT_EQ(c.num_query_descriptors, query.keypoints_xy.size() / 2);
  EXPECT_LE(c.num_ratio_test_passed, c.num_matches);
  EXPECT_LE(c.num_pool, c.num_ratio_test_passed);
  EXPECT_GE(c.num_pool, c.num_feature_confident);  // FC is a subset of M
  EXPECT_LE(c.num_images_ranked, c.num_images_voted);
  EXPECT_LE(c.num_images_voted, model.num_images());
  // Visibility: VC (top-k images) within the pool of the top-k1 images, within M.
  EXPECT_LE(c.num_visibility_confident, c.num_visibility_pool);
  EXPECT_LE(c.num_visibility_pool, c.num_pool);
  // Two-step: VC splits into VFC and VNFC; VFC-I are inferred from VNFC; VFC within FC.
  EXPECT_EQ(c.num_vfc + c.num_vnfc, c.num_visibility_confident);
  EXPECT_LE(c.num_vfc_inferred, c.num_vnfc);
  EXPECT_LE(c.num_vfc, c.num_feature_confident);
  // QSR: at most N, made of selected VFC and VFC-I.
  EXPECT_LE(c.num_selected, options.cascade.qsr_budget);
  EXPECT_EQ(c.num_selected, c.num_selected_vfc + c.num_selected_vfc_inferred);
  EXPECT_LE(c.num_selected_vfc, c.num_vfc);
  EXPECT_LE(c.num_selected_vfc_inferred, c.num_vfc_inferred);
  // Top-k images: at most k, sorted by score, each with a vote.
  EXPECT_LE(c.top_k_images.size(), options.cascade.top_k);
  EXPECT_FALSE(c.top_k_images.empty());
  for (size_t i = 1; i < c.top_k_images.size(); ++i) {
    EXPECT_GE(c.top_k_images[i - 1].score, c.top_k_images[i].score) << "rank " << i;
  }
  for (const auto& image : c.top_k_images) {
    EXPECT_LT(image.image_id, model.num_images());
    EXPECT_GE(image.num_votes, options.cascade.min_votes);
  }
  // Geometry stages.
  EXPECT_LE(p.auxiliary_inliers, c.num_selected);
  EXPECT_LE(p.num_geometry_filtered, c.num_visibility_pool);
  EXPECT_LE(p.final_inliers, p.num_geometry_filtered);
  EXPECT_EQ(r.num_inliers, p.final_inliers);
  EXPECT_EQ(r.inlier_query_indices.size(), r.num_inliers);
  EXPECT_EQ(r.inlier_point_ids.size(), r.num_inliers);
  for (size_t i = 0; i < r.num_inliers; ++i) {
    EXPECT_LT(r.inlier_query_indices[i], c.num_query_descriptors);
    EXPECT_LT(r.inlier_point_ids[i], model.num_points());
  }
  EXPECT_GE(p.auxiliary_iterations, 1u);
  EXPECT_LE(p.auxiliary_iterations, c.lowered_alpha_retry && options.lowered_alpha_auxiliary_ransac_iterations > 0
                                        ? options.lowered_alpha_auxiliary_ransac_iterations
                                        : options.pose.auxiliary_ransac_iterations);
  EXPECT_GE(p.final_iterations, 1u);
  EXPECT_LE(p.final_iterations, options.pose.final_ransac_iterations);
  if (!p.focal_known && options.pose.principal_focal_length) {
    EXPECT_FALSE(p.pfl_hypothesis_focals.empty());
    EXPECT_LE(p.pfl_hypothesis_focals.size(), options.pose.pfl_num_hypotheses);
    EXPECT_EQ(p.pfl_hypothesis_focals.size(), p.pfl_hypothesis_inliers.size());
    // The aux pose is one of the hypotheses: its focal is among theirs.
    EXPECT_NE(std::find(p.pfl_hypothesis_focals.begin(), p.pfl_hypothesis_focals.end(),
                        p.principal_focal_length),
              p.pfl_hypothesis_focals.end());
  }
  // The refinement's uncertainty: a depth sigma always, a focal sigma when f was estimated;
  // sub-pixel residuals on the castle; the focal trades against depth (correlation).
  if (options.pose.refine_final_pose) {
    EXPECT_GT(r.depth_stddev_m, 0.0);
    EXPECT_GT(p.refinement_pixel_sigma, 0.0);
    EXPECT_LT(p.refinement_pixel_sigma, 2.0);
    if (p.focal_known) {
      EXPECT_EQ(r.focal_stddev_px, 0.0);
    } else {
      EXPECT_GT(r.focal_stddev_px, 0.0);
      EXPECT_LT(r.focal_stddev_px, 0.02 * r.focal_length);
      EXPECT_GT(std::abs(p.focal_depth_correlation), 0.1);
      EXPECT_LE(std::abs(p.focal_depth_correlation), 1.0);
    }
  }
  // Timings: non-negative, and the stages fit into the total.
  const double stages[] = {p.quantization_ms, p.embedding_ms, p.keypoints_ms, c.matching_ms,
                           c.ratio_test_ms,
                           c.scoring_ms,      c.voting_ms,    c.visibility_ms,
                           c.two_step_ms,     c.qsr_ms,       p.auxiliary_pose_ms,
                           p.geometry_filter_ms, p.final_pose_ms, p.refinement_ms};
  double sum = 0;
  for (double ms : stages) {
    EXPECT_GE(ms, 0.0);
    sum += ms;
  }
  EXPECT_LE(sum, p.total_ms * 1.0001 + 1e-3);
}

TEST_F(CastleTest, StageCountsAreConsistentForEveryQueryInBothFocalModes) {
  for (const FocalMode mode : {FocalMode::kKnown, FocalMode::kUnknown}) {
    LocalizerOptions options = localizer_->options();
    options.focal_mode = mode;
    const auto results = LocalizeAll(*localizer_, queries_, options);
    for (size_t i = 0; i < queries_.size(); ++i) {
      ASSERT_TRUE(results[i].success) << results[i].failure_reason;
      ExpectConsistentCounts(queries_[i].entry.name, results[i], queries_[i].query, options,
                             *castle_->model);
    }
  }
}

TEST_F(CastleTest, PrintsStageTimings) {
  LocalizerOptions options = localizer_->options();
  for (const FocalMode mode : {FocalMode::kKnown, FocalMode::kUnknown}) {
    options.focal_mode = mode;
    // Warm the thread's scratch first so that the timings are those of a steady state.
    LocalizeAll(*localizer_, queries_, options);
    const auto results = LocalizeAll(*localizer_, queries_, options);
    std::printf("%s focal, ms: quant match ratio score vote vis 2step qsr aux geo final refine total\n",
                mode == FocalMode::kKnown ? "known" : "unknown");
    for (size_t i = 0; i < results.size(); ++i) {
      const auto& c = results[i].cascade;
      const auto& p = results[i].pose;
      std::printf("  %s %.2f %.2f %.2f %.2f %.2f %.2f %.2f %.2f %.2f %.2f %.2f %.2f %.2f\n",
                  queries_[i].entry.name.c_str(), p.quantization_ms, c.matching_ms,
                  c.ratio_test_ms, c.scoring_ms, c.voting_ms, c.visibility_ms, c.two_step_ms,
                  c.qsr_ms, p.auxiliary_pose_ms, p.geometry_filter_ms, p.final_pose_ms,
                  p.refinement_ms, p.total_ms);
      EXPECT_GT(p.total_ms, 0.0);
    }
  }
}

TEST_F(CastleTest, JsonCarriesThePoseCountsTopKAndTimings) {
  const auto result = localizer_->Localize(queries_[0].query.view());
  ASSERT_TRUE(result.ok()) << result.status().ToString();
  ASSERT_TRUE(result->success);
  const nlohmann::json j = LocalizationResultToJson(*result, /*include_inliers=*/true);
  EXPECT_TRUE(j.at("success").get<bool>());
  EXPECT_FALSE(j.contains("failure_reason"));
  for (const char* key : {"qw", "qx", "qy", "qz", "tx", "ty", "tz"}) {
    EXPECT_TRUE(j.at("cam_from_world").contains(key)) << key;
  }
  EXPECT_DOUBLE_EQ(j["cam_from_world"]["qw"].get<double>(), result->cam_from_world_rotation.w());
  EXPECT_DOUBLE_EQ(j["cam_from_world"]["tz"].get<double>(), result->cam_from_world_translation.z());
  ASSERT_EQ(j.at("camera_center").size(), 3u);
  EXPECT_DOUBLE_EQ(j["camera_center"][1].get<double>(), result->camera_center.y());
  EXPECT_DOUBLE_EQ(j.at("focal_length").get<double>(), result->focal_length);
  EXPECT_EQ(j.at("num_inliers").get<size_t>(), result->num_inliers);
  EXPECT_EQ(j.at("inlier_query_indices").size(), result->num_inliers);
  EXPECT_EQ(j.at("inlier_point_ids").size(), result->num_inliers);

  const auto& counts = j.at("counts");
  const std::pair<const char*, size_t> expected_counts[] = {
      {"query_descriptors", result->cascade.num_query_descriptors},
      {"matches", result->cascade.num_matches},
      {"ratio_test_passed", result->cascade.num_ratio_test_passed},
      {"pool_M", result->cascade.num_pool},
      {"feature_confident_FC", result->cascade.num_feature_confident},
      {"images_voted", result->cascade.num_images_voted},
      {"images_ranked", result->cascade.num_images_ranked},
      {"visibility_confident_VC", result->cascade.num_visibility_confident},
      {"visibility_pool", result->cascade.num_visibility_pool},
      {"VFC", result->cascade.num_vfc},
      {"VNFC", result->cascade.num_vnfc},
      {"VFC_I", result->cascade.num_vfc_inferred},
      {"qsr_selected", result->cascade.num_selected},
      {"qsr_selected_VFC", result->cascade.num_selected_vfc},
      {"qsr_selected_VFC_I", result->cascade.num_selected_vfc_inferred},
      {"auxiliary_inliers", result->pose.auxiliary_inliers},
      {"geometry_filtered", result->pose.num_geometry_filtered},
      {"final_inliers", result->pose.final_inliers}};
  for (const auto& [key, value] : expected_counts) {
    ASSERT_TRUE(counts.contains(key)) << key;
    EXPECT_EQ(counts[key].get<size_t>(), value) << key;
  }
  const auto& top_k = j.at("top_k_images");
  ASSERT_EQ(top_k.size(), result->cascade.top_k_images.size());
  for (size_t i = 0; i < top_k.size(); ++i) {
    EXPECT_EQ(top_k[i].at("image").get<uint32_t>(), result->cascade.top_k_images[i].image_id);
    EXPECT_EQ(top_k[i].at("votes").get<uint32_t>(), result->cascade.top_k_images[i].num_votes);
    EXPECT_DOUBLE_EQ(top_k[i].at("score").get<double>(), result->cascade.top_k_images[i].score);
  }
  for (const char* key : {"focal_known", "principal_focal_length", "pfl_hypothesis_focals",
                          "pfl_hypothesis_inliers", "auxiliary_iterations", "final_iterations"}) {
    EXPECT_TRUE(j.at("pose").contains(key)) << key;
  }
  for (const char* key : {"quantization", "embedding", "keypoints", "matching", "ratio_test",
                          "scoring", "voting",
                          "visibility", "two_step", "qsr", "auxiliary_pose", "geometry_filter",
                          "final_pose", "refinement", "total"}) {
    ASSERT_TRUE(j.at("timings_ms").contains(key)) << key;
    EXPECT_GE(j["timings_ms"][key].get<double>(), 0.0) << key;
  }
  EXPECT_DOUBLE_EQ(j["timings_ms"]["total"].get<double>(), result->pose.total_ms);

  EXPECT_DOUBLE_EQ(j.at("focal_stddev_px").get<double>(), result->focal_stddev_px);
  EXPECT_DOUBLE_EQ(j.at("depth_stddev_m").get<double>(), result->depth_stddev_m);
  EXPECT_DOUBLE_EQ(j["pose"].at("focal_depth_correlation").get<double>(),
                   result->pose.focal_depth_correlation);
  EXPECT_DOUBLE_EQ(j["pose"].at("refinement_pixel_sigma").get<double>(),
                   result->pose.refinement_pixel_sigma);

  const nlohmann::json without = LocalizationResultToJson(*result, /*include_inliers=*/false);
  EXPECT_FALSE(without.contains("inlier_query_indices"));
  EXPECT_FALSE(without.contains("inlier_point_ids"));
}

TEST_F(CastleTest, JsonOfAFailedQueryNamesTheReason) {
  // Far too many inliers required: the cascade runs, the final stage refuses.
  LocalizerOptions options = localizer_->options();
  options.pose.min_inliers = 1'000'000;
  const auto result = localizer_->Localize(queries_[0].query.view(), options);
  ASSERT_TRUE(result.ok()) << result.status().ToString();
  EXPECT_FALSE(result->success);
  EXPECT_FALSE(result->failure_reason.empty());
  const nlohmann::json j = LocalizationResultToJson(*result, false);
  EXPECT_FALSE(j.at("success").get<bool>());
  EXPECT_EQ(j.at("failure_reason").get<std::string>(), result->failure_reason);
}

}  // namespace
}  // namespace cpfloc::testing
