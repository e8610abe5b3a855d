#include "server/request_conversion.h"

#include <cmath>
#include <cstring>
#include <string>

#include "geometry/camera_model.h"
#include "util/untrusted_text.h"

namespace cpfloc::server {
namespace {

Status UintRange(const char* field, uint64_t value, uint64_t low, uint64_t high) {
  if (value < low || value > high) {
    return InvalidArgumentError(std::string("overrides.") + field + " is " +
                                std::to_string(value) + "; must be in [" + std::to_string(low) +
                                ", " + std::to_string(high) + "]");
  }
  return Status::Ok();
}

Status PositiveUpTo(const char* field, double value, double high) {
  if (!std::isfinite(value) || !(value > 0.0) || value > high) {
    return InvalidArgumentError(std::string("overrides.") + field + " is " +
                                std::to_string(value) + "; must be in (0, " +
                                std::to_string(high) + "]");
  }
  return Status::Ok();
}

Status ApplyOverrides(const v1::OptionOverrides& o, LocalizerOptions* options) {
  if (o.has_preset()) {
    auto preset = LocalizerOptions::Preset(o.preset().value());
    if (!preset.ok()) return preset.status().WithContext("overrides.preset");
    // The method's parameters are the preset's; how the server treats focal and principal
    // point, and the request limits, are deployment settings and stay.
    preset->focal_mode = options->focal_mode;
    preset->principal_point = options->principal_point;
    preset->max_features = options->max_features;
    preset->max_image_dimension = options->max_image_dimension;
    preset->prior = options->prior;
    *options = *preset;
  }
  if (o.has_focal_mode()) {
    if (o.focal_mode().value() == "auto") options->focal_mode = FocalMode::kAuto;
    else if (o.focal_mode().value() == "known") options->focal_mode = FocalMode::kKnown;
    else if (o.focal_mode().value() == "unknown") options->focal_mode = FocalMode::kUnknown;
    else {
      return InvalidArgumentError("overrides.focal_mode is '" + EchoUntrusted(o.focal_mode().value()) +
                                  "'; must be auto, known or unknown");
    }
  }
  if (o.has_auxiliary_ransac_iterations()) {
    CPFLOC_RETURN_IF_ERROR(UintRange("auxiliary_ransac_iterations", o.auxiliary_ransac_iterations().value(), 1, 10000));
    options->pose.auxiliary_ransac_iterations = o.auxiliary_ransac_iterations().value();
  }
  if (o.has_final_ransac_iterations()) {
    CPFLOC_RETURN_IF_ERROR(UintRange("final_ransac_iterations", o.final_ransac_iterations().value(), 1, 10000));
    options->pose.final_ransac_iterations = o.final_ransac_iterations().value();
  }
  if (o.has_final_inlier_threshold_px()) {
    CPFLOC_RETURN_IF_ERROR(PositiveUpTo("final_inlier_threshold_px", o.final_inlier_threshold_px().value(), 50.0));
    options->pose.final_inlier_threshold_px = o.final_inlier_threshold_px().value();
  }
  if (o.has_geometry_filter_threshold_px()) {
    CPFLOC_RETURN_IF_ERROR(PositiveUpTo("geometry_filter_threshold_px", o.geometry_filter_threshold_px().value(), 100.0));
    options->pose.geometry_filter_threshold_px = o.geometry_filter_threshold_px().value();
  }
  if (o.has_min_inliers()) {
    CPFLOC_RETURN_IF_ERROR(UintRange("min_inliers", o.min_inliers().value(), 3, 1000));
    options->pose.min_inliers = o.min_inliers().value();
  }
  if (o.has_ransac_seed()) options->pose.ransac_seed = o.ransac_seed().value();
  if (o.has_refine_final_pose()) options->pose.refine_final_pose = o.refine_final_pose().value();
  if (o.has_coarse_probes()) {
    CPFLOC_RETURN_IF_ERROR(UintRange("coarse_probes", o.coarse_probes().value(), 1, 16));
    options->coarse_probes = o.coarse_probes().value();
  }
  if (o.has_focal_prior_px() != o.has_focal_prior_relative_sigma()) {
    return InvalidArgumentError(std::string("overrides.") +
                                (o.has_focal_prior_px() ? "focal_prior_relative_sigma"
                                                        : "focal_prior_px") +
                                " is missing; a focal prior needs focal_prior_px and "
                                "focal_prior_relative_sigma");
  }
  if (o.has_focal_prior_px()) {
    CPFLOC_RETURN_IF_ERROR(PositiveUpTo("focal_prior_px", o.focal_prior_px().value(), 1e6));
    CPFLOC_RETURN_IF_ERROR(PositiveUpTo("focal_prior_relative_sigma",
                                        o.focal_prior_relative_sigma().value(), 10.0));
    options->pose.focal_prior_px = o.focal_prior_px().value();
    options->pose.focal_prior_relative_sigma = o.focal_prior_relative_sigma().value();
  }
  if (o.has_min_focal_px()) {
    CPFLOC_RETURN_IF_ERROR(PositiveUpTo("min_focal_px", o.min_focal_px().value(), 1e6));
    options->pose.min_focal_px = o.min_focal_px().value();
  }
  if (o.has_max_focal_px()) {
    CPFLOC_RETURN_IF_ERROR(PositiveUpTo("max_focal_px", o.max_focal_px().value(), 1e6));
    options->pose.max_focal_px = o.max_focal_px().value();
  }
  // The bounds above keep every field inside the options' own limits; check anyway.
  return options->Validate().WithContext("overrides");
}

}  // namespace

StatusOr<LocationPrior> ConvertPrior(const v1::PosePrior& in) {
  LocationPrior prior;
  prior.position = {in.position().x(), in.position().y(), in.position().z()};
  prior.radius_m = in.radius_m();
  if (in.has_cam_from_world_rotation()) {
    const v1::Quaternion& q = in.cam_from_world_rotation();
    prior.cam_from_world_rotation = std::array<double, 4>{q.w(), q.x(), q.y(), q.z()};
  }
  if (in.has_gravity_camera()) {
    prior.gravity_camera = std::array<double, 3>{in.gravity_camera().x(), in.gravity_camera().y(),
                                                 in.gravity_camera().z()};
  }
  if (in.has_gravity_world()) {
    prior.gravity_world = std::array<double, 3>{in.gravity_world().x(), in.gravity_world().y(),
                                                in.gravity_world().z()};
  }
  prior.max_angle_deg = in.max_angle_deg();
  if (!prior.has_orientation() && prior.max_angle_deg != 0.0) {
    return InvalidArgumentError("prior.max_angle_deg is " + std::to_string(prior.max_angle_deg) +
                                " without cam_from_world_rotation or gravity; give one or leave it 0");
  }
  CPFLOC_RETURN_IF_ERROR(ValidateLocationPrior(prior, "prior"));
  return prior;
}

Status ConvertRequest(const v1::LocalizeRequest& request, const LocalizerOptions& base,
                      const RequestLimits& limits, ConvertedRequest* out) {
  const uint32_t width = request.image_width(), height = request.image_height();
  if (width == 0 || height == 0 || width > limits.max_image_dimension ||
      height > limits.max_image_dimension) {
    return InvalidArgumentError("image_width x image_height is " + std::to_string(width) + "x" +
                                std::to_string(height) + "; each must be in [1, " +
                                std::to_string(limits.max_image_dimension) + "]");
  }
  const bool has_floats = request.keypoints_xy_size() > 0;
  const bool has_bytes = !request.keypoints_f32().empty();
  if (has_floats && has_bytes) {
    return InvalidArgumentError("keypoints_xy and keypoints_f32 are both set; send exactly one");
  }
  std::span<const float> keypoints;
  if (has_bytes) {
    const std::string& bytes = request.keypoints_f32();
    if (bytes.size() % (2 * sizeof(float)) != 0) {
      return InvalidArgumentError("keypoints_f32 has " + std::to_string(bytes.size()) +
                                  " bytes; must be 8 (two float32) per keypoint");
    }
    out->keypoint_storage.resize(bytes.size() / sizeof(float));
    std::memcpy(out->keypoint_storage.data(), bytes.data(), bytes.size());
    keypoints = out->keypoint_storage;
  } else {
    if (request.keypoints_xy_size() % 2 != 0) {
      return InvalidArgumentError("keypoints_xy has " + std::to_string(request.keypoints_xy_size()) +
                                  " values; must be 2 (x, y) per keypoint");
    }
    keypoints = std::span<const float>(request.keypoints_xy().data(),
                                       static_cast<size_t>(request.keypoints_xy_size()));
  }
  const size_t num_keypoints = keypoints.size() / 2;
  if (num_keypoints == 0) {
    return InvalidArgumentError("keypoints_xy / keypoints_f32 are empty; need at least 1 keypoint");
  }
  if (num_keypoints > limits.max_features) {
    return InvalidArgumentError("the request has " + std::to_string(num_keypoints) +
                                " keypoints; the limit (max_features_per_request) is " +
                                std::to_string(limits.max_features));
  }
  const std::string& descriptors = request.descriptors();
  if (descriptors.size() != num_keypoints * 128) {
    return InvalidArgumentError("descriptors has " + std::to_string(descriptors.size()) +
                                " bytes for " + std::to_string(num_keypoints) +
                                " keypoints; must be 128 per keypoint (" +
                                std::to_string(num_keypoints * 128) + ")");
  }
  for (size_t i = 0; i < num_keypoints; ++i) {
    const float x = keypoints[2 * i], y = keypoints[2 * i + 1];
    if (!std::isfinite(x) || !std::isfinite(y)) {
      return InvalidArgumentError("keypoint " + std::to_string(i) +
                                  " has a NaN or infinite coordinate");
    }
    if (x < 0.0f || y < 0.0f || x > static_cast<float>(width) || y > static_cast<float>(height)) {
      return InvalidArgumentError("keypoint " + std::to_string(i) + " (" + std::to_string(x) +
                                  ", " + std::to_string(y) + ") is outside the image [0, " +
                                  std::to_string(width) + "] x [0, " + std::to_string(height) +
                                  "]");
    }
  }

  out->query = QueryView{};
  out->query.image_width = width;
  out->query.image_height = height;
  out->query.keypoints_xy = keypoints;
  out->query.descriptors = std::span<const uint8_t>(
      reinterpret_cast<const uint8_t*>(descriptors.data()), descriptors.size());
  if (request.has_intrinsics()) {
    const v1::Intrinsics& in = request.intrinsics();
    const int id = CameraModel::ModelIdFromName(in.model());
    if (id < 0) {
      return InvalidArgumentError("intrinsics.model is '" + EchoUntrusted(in.model()) + "'; must be one of " +
                                  CameraModel::SupportedModelNames());
    }
    out->intrinsics.colmap_model_id = id;
    out->intrinsics.params.assign(in.params().begin(), in.params().end());
    // Checks the parameter count, finiteness, focal > 0 and the principal point in the image.
    auto camera = CameraModel::Create(id, static_cast<int>(width), static_cast<int>(height),
                                      out->intrinsics.params);
    if (!camera.ok()) return camera.status().WithContext("intrinsics");
    out->query.intrinsics = &out->intrinsics;
  }

  if (request.has_prior()) {
    CPFLOC_ASSIGN_OR_RETURN(out->prior, ConvertPrior(request.prior()));
    out->query.prior = &out->prior;
  }
  if (!std::isfinite(request.timestamp_s()) || request.timestamp_s() < 0.0) {
    return InvalidArgumentError("timestamp_s is " + std::to_string(request.timestamp_s()) +
                                "; must be finite and >= 0 (0 = arrival time)");
  }

  out->options = base;
  out->options.max_features = limits.max_features;
  out->options.max_image_dimension = limits.max_image_dimension;
  if (request.has_overrides()) CPFLOC_RETURN_IF_ERROR(ApplyOverrides(request.overrides(), &out->options));
  if (out->options.focal_mode == FocalMode::kKnown && out->query.intrinsics == nullptr) {
    return InvalidArgumentError("overrides.focal_mode is 'known' but intrinsics is not set");
  }
  return Status::Ok();
}

void FillResponse(const LocalizationResult& result, bool return_inliers,
                  v1::LocalizeResponse* response) {
  response->set_success(result.success);
  response->set_failure_reason(result.failure_reason);
  auto* q = response->mutable_cam_from_world_rotation();
  q->set_w(result.cam_from_world_rotation.w());
  q->set_x(result.cam_from_world_rotation.x());
  q->set_y(result.cam_from_world_rotation.y());
  q->set_z(result.cam_from_world_rotation.z());
  auto* t = response->mutable_cam_from_world_translation();
  t->set_x(result.cam_from_world_translation.x());
  t->set_y(result.cam_from_world_translation.y());
  t->set_z(result.cam_from_world_translation.z());
  auto* c = response->mutable_camera_center();
  c->set_x(result.camera_center.x());
  c->set_y(result.camera_center.y());
  c->set_z(result.camera_center.z());
  response->set_focal_length(result.focal_length);
  response->set_focal_stddev_px(result.focal_stddev_px);
  response->set_depth_stddev_m(result.depth_stddev_m);
  response->set_num_inliers(static_cast<uint32_t>(result.num_inliers));
  if (return_inliers) {
    response->mutable_inlier_keypoint_indices()->Add(result.inlier_query_indices.begin(),
                                                     result.inlier_query_indices.end());
    response->mutable_inlier_point_ids()->Add(result.inlier_point_ids.begin(),
                                              result.inlier_point_ids.end());
  }
  const CascadeDiagnostics& cd = result.cascade;
  const PoseDiagnostics& pd = result.pose;
  v1::Diagnostics* d = response->mutable_diagnostics();
  d->set_num_query_descriptors(cd.num_query_descriptors);
  d->set_num_matches(cd.num_matches);
  d->set_num_ratio_test_passed(cd.num_ratio_test_passed);
  d->set_num_pool(cd.num_pool);
  d->set_num_feature_confident(cd.num_feature_confident);
  d->set_effective_confidence_threshold(cd.effective_confidence_threshold);
  d->set_lowered_alpha_retry(cd.lowered_alpha_retry);
  d->set_prior_hamming_threshold(cd.prior_hamming_threshold);
  d->set_num_images_voted(cd.num_images_voted);
  d->set_num_images_ranked(cd.num_images_ranked);
  d->set_num_visibility_confident(cd.num_visibility_confident);
  d->set_num_visibility_pool(cd.num_visibility_pool);
  d->set_num_vfc(cd.num_vfc);
  d->set_num_vnfc(cd.num_vnfc);
  d->set_num_vfc_inferred(cd.num_vfc_inferred);
  d->set_num_selected(cd.num_selected);
  d->set_auxiliary_inliers(pd.auxiliary_inliers);
  d->set_principal_focal_length(pd.principal_focal_length);
  d->set_num_geometry_filtered(pd.num_geometry_filtered);
  d->set_final_inliers(pd.final_inliers);
  d->set_focal_known(pd.focal_known);
  d->set_quantization_ms(pd.quantization_ms);
  d->set_embedding_ms(pd.embedding_ms);
  d->set_keypoints_ms(pd.keypoints_ms);
  d->set_matching_ms(cd.matching_ms);
  d->set_ratio_test_ms(cd.ratio_test_ms);
  d->set_scoring_ms(cd.scoring_ms);
  d->set_voting_ms(cd.voting_ms);
  d->set_visibility_ms(cd.visibility_ms);
  d->set_two_step_ms(cd.two_step_ms);
  d->set_qsr_ms(cd.qsr_ms);
  d->set_auxiliary_pose_ms(pd.auxiliary_pose_ms);
  d->set_geometry_filter_ms(pd.geometry_filter_ms);
  d->set_final_pose_ms(pd.final_pose_ms);
  d->set_refinement_ms(pd.refinement_ms);
  d->set_refinement_pixel_sigma(pd.refinement_pixel_sigma);
  d->set_focal_depth_correlation(pd.focal_depth_correlation);
  d->set_pipeline_total_ms(pd.total_ms);
  const PriorDiagnostics& prior = result.prior;
  d->set_prior_given(prior.given);
  d->set_prior_used(prior.used);
  d->set_prior_images_kept(prior.images_kept);
  d->set_prior_matched_no_image(prior.matched_no_image);
  d->set_prior_fell_back(prior.fell_back);
  d->set_prior_slack_retry(prior.slack_retry);
  d->set_prior_restricted_ms(prior.restricted_ms);
  d->set_prior_failure_reason(prior.restricted_failure);
}

}  // namespace cpfloc::server
