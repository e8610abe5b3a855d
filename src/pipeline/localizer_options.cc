#include "pipeline/localizer_options.h"

#include <array>
#include <cmath>
#include <string>

namespace cpfloc {
namespace {

// BuildOptions::build_coarse_probes: the probes the builder assigns the map's descriptors with
// (the model does not record it).
constexpr uint32_t kPaperCoarseProbes = 4;

Status Positive(const char* field, double value) {
  if (!(value > 0.0) || !std::isfinite(value)) {
    return InvalidArgumentError(std::string(field) + " is " + std::to_string(value) +
                                "; must be a positive finite number");
  }
  return Status::Ok();
}

}  // namespace

Status PoseStageOptions::Validate() const {
  if (auxiliary_ransac_iterations < 1 || auxiliary_ransac_iterations > 1'000'000) {
    return InvalidArgumentError("auxiliary_ransac_iterations is " +
                                std::to_string(auxiliary_ransac_iterations) +
                                "; must be in [1, 1000000]");
  }
  if (final_ransac_iterations < 1 || final_ransac_iterations > 1'000'000) {
    return InvalidArgumentError("final_ransac_iterations is " +
                                std::to_string(final_ransac_iterations) +
                                "; must be in [1, 1000000]");
  }
  CPFLOC_RETURN_IF_ERROR(Positive("auxiliary_inlier_threshold_px", auxiliary_inlier_threshold_px));
  CPFLOC_RETURN_IF_ERROR(Positive("geometry_filter_threshold_px", geometry_filter_threshold_px));
  CPFLOC_RETURN_IF_ERROR(Positive("final_inlier_threshold_px", final_inlier_threshold_px));
  if (pfl_num_hypotheses < 1 || pfl_num_hypotheses > 1000) {
    return InvalidArgumentError("pfl_num_hypotheses is " + std::to_string(pfl_num_hypotheses) +
                                "; must be in [1, 1000]");
  }
  if (!(pfl_inlier_ratio > 0.0 && pfl_inlier_ratio <= 1.0)) {
    return InvalidArgumentError("pfl_inlier_ratio is " + std::to_string(pfl_inlier_ratio) +
                                "; must be in (0, 1]");
  }
  if (refinement_rounds < 1 || refinement_rounds > 20) {
    return InvalidArgumentError("refinement_rounds is " + std::to_string(refinement_rounds) +
                                "; must be in [1, 20]");
  }
  if (min_inliers < 4) {
    return InvalidArgumentError("min_inliers is " + std::to_string(min_inliers) +
                                "; must be >= 4");
  }
  CPFLOC_RETURN_IF_ERROR(Positive("min_focal_factor", min_focal_factor));
  if (!(max_focal_factor > min_focal_factor) || !std::isfinite(max_focal_factor)) {
    return InvalidArgumentError("max_focal_factor is " + std::to_string(max_focal_factor) +
                                "; must be finite and > min_focal_factor (" +
                                std::to_string(min_focal_factor) + ")");
  }
  if (focal_prior_px != 0.0 || focal_prior_relative_sigma != 0.0) {
    CPFLOC_RETURN_IF_ERROR(Positive("focal_prior_px", focal_prior_px));
    CPFLOC_RETURN_IF_ERROR(Positive("focal_prior_relative_sigma", focal_prior_relative_sigma));
    if (focal_prior_relative_sigma > 10.0) {
      return InvalidArgumentError("focal_prior_relative_sigma is " +
                                  std::to_string(focal_prior_relative_sigma) +
                                  "; must be <= 10 (a relative 1-sigma uncertainty)");
    }
  }
  if (focal_grid_step != 0.0) {
    if (!(focal_grid_step > 1.0 && focal_grid_step <= 10.0)) {
      return InvalidArgumentError("focal_grid_step is " + std::to_string(focal_grid_step) +
                                  "; must be 0 (off) or in (1, 10]");
    }
    if (focal_grid_iterations < 1 || focal_grid_iterations > 1'000'000) {
      return InvalidArgumentError("focal_grid_iterations is " + std::to_string(focal_grid_iterations) +
                                  "; must be in [1, 1000000] with a focal grid step");
    }
  }
  if (min_focal_px != 0.0) CPFLOC_RETURN_IF_ERROR(Positive("min_focal_px", min_focal_px));
  if (max_focal_px != 0.0) {
    CPFLOC_RETURN_IF_ERROR(Positive("max_focal_px", max_focal_px));
    if (max_focal_px <= min_focal_px) {
      return InvalidArgumentError("max_focal_px is " + std::to_string(max_focal_px) +
                                  "; must be > min_focal_px (" + std::to_string(min_focal_px) + ")");
    }
  }
  if (!(ransac_confidence > 0.0 && ransac_confidence <= 1.0)) {
    return InvalidArgumentError("ransac_confidence is " + std::to_string(ransac_confidence) +
                                "; must be in (0, 1]");
  }
  return Status::Ok();
}

StatusOr<std::pair<double, double>> PoseStageOptions::FocalRangePx(
    double max_image_dimension) const {
  const double low = min_focal_px > 0.0 ? min_focal_px : min_focal_factor * max_image_dimension;
  const double high = max_focal_px > 0.0 ? max_focal_px : max_focal_factor * max_image_dimension;
  if (!(high > low)) {
    return InvalidArgumentError("focal range [" + std::to_string(low) + ", " + std::to_string(high) +
                                "] px (min_focal_px / min_focal_factor, max_focal_px / "
                                "max_focal_factor for an image of " +
                                std::to_string(max_image_dimension) + " px) is empty");
  }
  return std::make_pair(low, high);
}

Status PriorOptions::Validate() const {
  const auto positive = [](const char* name, double value) -> Status {
    if (!std::isfinite(value) || !(value > 0.0) || value > 1e7) {
      return InvalidArgumentError(std::string("prior.") + name + " is " + std::to_string(value) +
                                  "; must be in (0, 1e7]");
    }
    return Status::Ok();
  };
  CPFLOC_RETURN_IF_ERROR(positive("stream_radius_m", stream_radius_m));
  CPFLOC_RETURN_IF_ERROR(positive("stream_max_radius_m", stream_max_radius_m));
  if (!std::isfinite(stream_radius_growth_m_per_s) || stream_radius_growth_m_per_s < 0.0 ||
      stream_radius_growth_m_per_s > 1e5) {
    return InvalidArgumentError("prior.stream_radius_growth_m_per_s is " +
                                std::to_string(stream_radius_growth_m_per_s) +
                                "; must be in [0, 1e5]");
  }
  if (hamming_slack > 128) {
    return InvalidArgumentError("prior.hamming_slack is " + std::to_string(hamming_slack) +
                                "; must be in [0, 128] (bits)");
  }
  if (stream_max_radius_m < stream_radius_m) {
    return InvalidArgumentError("prior.stream_max_radius_m is " + std::to_string(stream_max_radius_m) +
                                "; must be >= stream_radius_m = " + std::to_string(stream_radius_m));
  }
  return Status::Ok();
}

Status LocalizerOptions::Validate() const {
  CPFLOC_RETURN_IF_ERROR(cascade.Validate());
  CPFLOC_RETURN_IF_ERROR(pose.Validate());
  CPFLOC_RETURN_IF_ERROR(prior.Validate());
  if (coarse_probes < 1 || coarse_probes > 65535) {
    return InvalidArgumentError("coarse_probes is " + std::to_string(coarse_probes) +
                                "; must be in [1, 65535]");
  }
  if (quantizer_search > 3) {
    return InvalidArgumentError("quantizer_search is " + std::to_string(quantizer_search) +
                                "; must be 0, 1, 2 or 3");
  }
  if (intra_query_threads < 1 || intra_query_threads > kMaxIntraQueryThreads) {
    return InvalidArgumentError("intra_query_threads is " + std::to_string(intra_query_threads) +
                                "; must be in [1, " + std::to_string(kMaxIntraQueryThreads) + "]");
  }
  if (lowered_alpha_auxiliary_ransac_iterations > 1'000'000) {
    return InvalidArgumentError("lowered_alpha_auxiliary_ransac_iterations is " +
                                std::to_string(lowered_alpha_auxiliary_ransac_iterations) +
                                "; must be in [0, 1000000] (0: auxiliary_ransac_iterations)");
  }
  if (lowered_alpha_focal_grid_step != 0.0 &&
      !(lowered_alpha_focal_grid_step > 1.0 && lowered_alpha_focal_grid_step <= 10.0)) {
    return InvalidArgumentError("lowered_alpha_focal_grid_step is " +
                                std::to_string(lowered_alpha_focal_grid_step) +
                                "; must be 0 (off) or in (1, 10]");
  }
  if (lowered_alpha_focal_grid_step != 0.0 &&
      (lowered_alpha_focal_grid_iterations < 1 || lowered_alpha_focal_grid_iterations > 1'000'000)) {
    return InvalidArgumentError("lowered_alpha_focal_grid_iterations is " +
                                std::to_string(lowered_alpha_focal_grid_iterations) +
                                "; must be in [1, 1000000] with a focal grid step");
  }
  if (max_features < 1) return InvalidArgumentError("max_features is 0; must be >= 1");
  if (max_image_dimension < 1) return InvalidArgumentError("max_image_dimension is 0; must be >= 1");
  return Status::Ok();
}

LocalizerOptions LocalizerOptions::PaperPreset() {
  LocalizerOptions options;
  options.cascade.ratio_test_offset = false;
  options.cascade.min_feature_confident = 0;  // the paper's fixed alpha
  options.pose.ransac_confidence = 1.0;
  options.pose.msac_scoring = false;
  options.pose.deduplicate_hypotheses = false;
  options.pose.pfl_lower_median = true;
  // The authors' PFL loop: each RANSAC sample's best P4Pf root is its hypothesis.
  options.pose.pfl_one_hypothesis_per_sample = true;
  // Without a refinement, a focal biased by distorted keypoints stays in the pose: step 9 again
  // on undistorted keypoints when the request's distortion is known (the paper knows none).
  options.pose.pfl_undistort_selection = true;
  options.pose.refine_final_pose = false;
  options.pose.local_optimization = false;
  options.pose.geometry_filter_whole_pool = false;  // step 10 on M^{d(k1)}
  options.lowered_alpha_focal_grid_step = 0.0;      // P4Pf only (no retry either: alpha is fixed)
  options.coarse_probes = kPaperCoarseProbes;
  return options;
}

StatusOr<LocalizerOptions> LocalizerOptions::Preset(std::string_view name) {
  if (name == "paper") return PaperPreset();
  auto cascade = CascadeOptions::PresetByName(name);
  if (!cascade.ok()) {
    std::string known;
    for (std::string_view n : PresetNames()) known += (known.empty() ? "" : ", ") + std::string(n);
    return InvalidArgumentError("preset '" + std::string(name) + "' is unknown; known presets: " +
                                known);
  }
  LocalizerOptions options;
  options.cascade = *cascade;
  // The pose-stage parameters are the same in all the paper's settings (METHOD.md's table).
  return options;
}

std::span<const std::string_view> LocalizerOptions::PresetNames() {
  static constexpr std::array<std::string_view, 5> kNames = {"dubrovnik", "robotcar", "aachen",
                                                             "sf0", "paper"};
  return kNames;
}

}  // namespace cpfloc
