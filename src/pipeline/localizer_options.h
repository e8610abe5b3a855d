// All options of one localization: the filtering cascade (steps 1-8) and the geometry stages
// (steps 9-11) of METHOD.md, with the paper's Dubrovnik defaults, plus the beyond-the-paper
// switches (LO-RANSAC, final refinement) that stay off until measured to help.
#pragma once

#include <cstdint>
#include <span>
#include <string_view>
#include <utility>

#include "filtering/cascade_options.h"
#include "util/status.h"

namespace cpfloc {

// Which focal length the pose stages use.
enum class FocalMode {
  kAuto,     // the request's intrinsics when it has them, else unknown
  kKnown,    // the request's intrinsics (an error if it has none)
  kUnknown,  // only the image size: P4Pf + principal focal length (the paper's main setting)
};

struct PoseStageOptions {
  // Step 9: auxiliary pose by RANSAC on the QSR selection (P4Pf, or P3P with known intrinsics).
  uint32_t auxiliary_ransac_iterations = 1000;  // RANSAC iterations, aux pose (step 9)
  double auxiliary_inlier_threshold_px = 10.0;  // inlier threshold of the aux RANSAC (= theta)
  // Step 9, principal focal length (PFL): of the hypotheses with > pfl_inlier_ratio * best
  // inliers, the top pfl_num_hypotheses; the aux pose is the one with the median focal.
  uint32_t pfl_num_hypotheses = 10;
  double pfl_inlier_ratio = 0.7;
  bool principal_focal_length = true;  // false: ablation "without PFL" (best-inlier hypothesis)
  // The paper draws all 1000 aux samples; with early stopping (ransac_confidence) a clean
  // selection stops after a handful, leaving PFL too few hypotheses to take a median of.
  uint32_t pfl_min_iterations = 64;
  // Step 10: keep pool matches M^{d(k1)} whose reprojection error under the aux pose < theta.
  double geometry_filter_threshold_px = 10.0;  // theta
  // Step 11: P3P RANSAC with focal f on the geometry-filtered matches.
  uint32_t final_ransac_iterations = 1000;
  double final_inlier_threshold_px = 4.0;
  uint32_t min_inliers = 12;  // a query is localized with >= 12 final inliers
  // Plausible focal range for P4Pf, as multiples of max(width, height): 0.3 ~ 118 deg and
  // 10 ~ 5.7 deg horizontal field of view for a landscape image.
  double min_focal_factor = 0.3;
  double max_focal_factor = 10.0;
  // RANSAC stops early once this confidence of having sampled an all-inlier set is reached
  // (1.0 disables early stopping: the paper's fixed iteration counts).
  double ransac_confidence = 0.9999;
  uint64_t ransac_seed = 0;  // RANSAC is deterministic per query for a seed
  // Beyond the paper (off by default until measured to help, see docs/BENCHMARKS.md):
  bool local_optimization = false;  // LO-RANSAC in both RANSAC stages
  // Measured to help (docs/BENCHMARKS.md: castle median 14 cm -> 1.2 cm with known intrinsics),
  // so on by default; false restores the paper's plain final RANSAC pose.
  bool refine_final_pose = true;    // robust non-linear refinement of the final pose on its inliers
  bool refine_focal = true;         // with refine_final_pose and an unknown focal: refine f too
  uint32_t refinement_rounds = 3;   // refine / re-select inliers rounds (stops when stable)
  // Beyond the paper (issue 17), what a request may know of an unknown focal. A focal prior:
  // the refinement adds ((log f - log focal_prior_px) / focal_prior_relative_sigma)^2, in units
  // of the inliers' pixel noise, to its cost (0: no prior; the sigma is relative, 0.05 = 5 %).
  double focal_prior_px = 0.0;
  double focal_prior_relative_sigma = 0.0;
  // A focal range in pixels for P4Pf (step 9); 0 keeps the factor range above
  // (min/max_focal_factor * max(width, height)). It does not bound the refinement.
  double min_focal_px = 0.0;
  double max_focal_px = 0.0;

  Status Validate() const;

  // The focal range in pixels for an image whose larger side is `max_image_dimension`:
  // min/max_focal_px where set, else the factor range. Error: an empty range, naming the fields.
  StatusOr<std::pair<double, double>> FocalRangePx(double max_image_dimension) const;
};

// Where the principal point comes from when the focal is unknown.
enum class UnknownFocalPrincipalPoint {
  kFromIntrinsics,  // the request's intrinsics when it has them (focal ignored), else the centre
  kImageCenter,     // always the image centre: only the image size is used
};

struct LocalizerOptions {
  CascadeOptions cascade;
  PoseStageOptions pose;
  FocalMode focal_mode = FocalMode::kAuto;
  UnknownFocalPrincipalPoint principal_point = UnknownFocalPrincipalPoint::kFromIntrinsics;
  // Coarse cells searched per query descriptor when quantizing (step 1).
  uint32_t coarse_probes = 2;
  // Request limits (validation, not the method).
  uint32_t max_features = 100000;
  uint32_t max_image_dimension = 100000;

  Status Validate() const;

  // Presets of METHOD.md's table: "dubrovnik" (default; also "robotcar"), "aachen", "sf0".
  static StatusOr<LocalizerOptions> Preset(std::string_view name);
};

}  // namespace cpfloc
