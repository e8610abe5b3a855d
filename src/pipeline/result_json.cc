#include "pipeline/result_json.h"

namespace cpfloc {

nlohmann::json LocalizationResultToJson(const LocalizationResult& r, bool include_inliers) {
  nlohmann::json j;
  j["success"] = r.success;
  if (!r.success) j["failure_reason"] = r.failure_reason;
  const auto& q = r.cam_from_world_rotation;
  j["cam_from_world"] = {{"qw", q.w()}, {"qx", q.x()}, {"qy", q.y()}, {"qz", q.z()},
                         {"tx", r.cam_from_world_translation.x()},
                         {"ty", r.cam_from_world_translation.y()},
                         {"tz", r.cam_from_world_translation.z()}};
  j["camera_center"] = {r.camera_center.x(), r.camera_center.y(), r.camera_center.z()};
  j["focal_length"] = r.focal_length;
  j["focal_stddev_px"] = r.focal_stddev_px;
  j["depth_stddev_m"] = r.depth_stddev_m;
  j["num_inliers"] = r.num_inliers;
  if (include_inliers) {
    j["inlier_query_indices"] = r.inlier_query_indices;
    j["inlier_point_ids"] = r.inlier_point_ids;
  }
  const CascadeDiagnostics& c = r.cascade;
  nlohmann::json top_k = nlohmann::json::array();
  for (const auto& image : c.top_k_images) {
    top_k.push_back({{"image", image.image_id},
                     {"votes", image.num_votes},
                     {"score", image.score},
                     {"mean_hamming_distance", image.mean_hamming_distance}});
  }
  j["counts"] = {{"query_descriptors", c.num_query_descriptors},
                 {"zero_descriptors", c.num_zero_descriptors},
                 {"matches", c.num_matches},
                 {"ratio_test_passed", c.num_ratio_test_passed},
                 {"pool_M", c.num_pool},
                 {"feature_confident_FC", c.num_feature_confident},
                 {"effective_alpha", c.effective_confidence_threshold},
                 {"lowered_alpha_retry", c.lowered_alpha_retry},
                 {"prior_hamming_threshold", c.prior_hamming_threshold},
                 {"images_voted", c.num_images_voted},
                 {"images_ranked", c.num_images_ranked},
                 {"top_k_skipped", c.num_top_k_skipped},
                 {"visibility_confident_VC", c.num_visibility_confident},
                 {"visibility_pool", c.num_visibility_pool},
                 {"VFC", c.num_vfc},
                 {"VNFC", c.num_vnfc},
                 {"VFC_I", c.num_vfc_inferred},
                 {"qsr_selected", c.num_selected},
                 {"qsr_selected_VFC", c.num_selected_vfc},
                 {"qsr_selected_VFC_I", c.num_selected_vfc_inferred},
                 {"qsr_selected_per_bin", c.selected_per_bin},
                 {"auxiliary_inliers", r.pose.auxiliary_inliers},
                 {"geometry_filtered", r.pose.num_geometry_filtered},
                 {"final_inliers", r.pose.final_inliers}};
  j["top_k_images"] = top_k;
  j["pose"] = {{"focal_known", r.pose.focal_known},
               {"principal_focal_length", r.pose.principal_focal_length},
               {"pfl_hypothesis_focals", r.pose.pfl_hypothesis_focals},
               {"pfl_hypothesis_inliers", r.pose.pfl_hypothesis_inliers},
               {"auxiliary_iterations", r.pose.auxiliary_iterations},
               {"auxiliary_lo_runs", r.pose.auxiliary_lo_runs},
               {"auxiliary_focal_grid_iterations", r.pose.auxiliary_focal_grid_iterations},
               {"auxiliary_focal_grid", r.pose.auxiliary_focal_grid},
               {"final_iterations", r.pose.final_iterations},
               {"final_lo_runs", r.pose.final_lo_runs},
               {"refined", r.pose.refined},
               {"refinement_pixel_sigma", r.pose.refinement_pixel_sigma},
               {"focal_depth_correlation", r.pose.focal_depth_correlation}};
  if (!r.pose.refinement_rejection.empty()) {
    j["pose"]["refinement_rejection"] = r.pose.refinement_rejection;
  }
  if (r.prior.given) {
    j["prior"] = {{"used", r.prior.used},
                  {"images_kept", r.prior.images_kept},
                  {"matched_no_image", r.prior.matched_no_image},
                  {"slack_retry", r.prior.slack_retry},
                  {"fell_back", r.prior.fell_back},
                  {"restricted_ms", r.prior.restricted_ms}};
    if (!r.prior.restricted_failure.empty()) j["prior"]["restricted_failure"] = r.prior.restricted_failure;
  }
  j["timings_ms"] = {{"quantization", r.pose.quantization_ms},
                     {"embedding", r.pose.embedding_ms},
                     {"keypoints", r.pose.keypoints_ms},
                     {"matching", c.matching_ms},
                     {"ratio_test", c.ratio_test_ms},
                     {"scoring", c.scoring_ms},
                     {"voting", c.voting_ms},
                     {"visibility", c.visibility_ms},
                     {"two_step", c.two_step_ms},
                     {"qsr", c.qsr_ms},
                     {"auxiliary_pose", r.pose.auxiliary_pose_ms},
                     {"geometry_filter", r.pose.geometry_filter_ms},
                     {"final_pose", r.pose.final_pose_ms},
                     {"refinement", r.pose.refinement_ms},
                     {"total", r.pose.total_ms}};
  return j;
}

}  // namespace cpfloc
