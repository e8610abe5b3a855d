// All options of one localization: the filtering cascade (steps 1-8) and the geometry stages
// (steps 9-11) of METHOD.md, with the paper's Dubrovnik defaults where the paper gives one, and
// the switches by which our defaults deviate from the paper (each keeps the paper's behaviour
// reachable by name; docs/LOCALIZER.md lists them, docs/BENCHMARKS.md measures them). The
// `paper` preset sets every one of them to the paper's (and its authors' code's) behaviour.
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
  // Deviation (paper silent): for an even count of PFL hypotheses, true takes the lower of the
  // two middle focals (the authors' code); false (ours) the middle one with more inliers.
  bool pfl_lower_median = false;
  // Deviation (paper: "the top-10 pose hypotheses"): false (ours) makes every P4Pf solution a
  // PFL candidate; true only each RANSAC sample's best solution (the authors' code).
  bool pfl_one_hypothesis_per_sample = false;
  // The paper knows no distortion. With an unknown focal and the request's distortion, P4Pf's
  // pinhole fit on distorted keypoints biases f (south_building, k = -0.02: -0.36 % median over
  // its queries). true runs step 9 a second time on its selection undistorted with the first
  // pass's f: the `paper` preset, which has no refinement to remove the bias. false (ours): one
  // pass; our refinement re-estimates f on undistorted keypoints, and a second pass measured no
  // better with it (docs/BENCHMARKS.md, "Paper preset, unknown focal").
  bool pfl_undistort_selection = false;
  // Deviation: true (ours) keeps a hypothesis found again (same inliers and MSAC score) once
  // among the PFL hypotheses; false keeps every one, as the paper's loop does.
  bool deduplicate_hypotheses = true;
  // Step 10: keep pool matches M^{d(k1)} whose reprojection error under the aux pose < theta.
  double geometry_filter_threshold_px = 10.0;  // theta
  // Deviation: true (ours) filters the whole pool M (every match past the ratio test), not only
  // M^{d(k1)}: correct matches of points that no top-k1 image sees (short tracks, few keypoints)
  // come back once the aux pose is known. false is the paper's step 10.
  bool geometry_filter_whole_pool = true;
  // Step 11: P3P RANSAC with focal f on the geometry-filtered matches.
  uint32_t final_ransac_iterations = 1000;
  double final_inlier_threshold_px = 4.0;
  uint32_t min_inliers = 12;  // a query is localized with >= 12 final inliers
  // Plausible focal range for P4Pf, as multiples of max(width, height): 0.3 ~ 118 deg and
  // 10 ~ 5.7 deg horizontal field of view for a landscape image.
  double min_focal_factor = 0.3;
  double max_focal_factor = 10.0;
  // Deviation: RANSAC stops early once this confidence of having sampled an all-inlier set is
  // reached (ours, 0.9999); 1.0 disables early stopping: the paper's fixed iteration counts.
  double ransac_confidence = 0.9999;
  // Deviation: true (ours) ranks RANSAC hypotheses by MSAC score in both stages; false by
  // inlier count (the paper: "the pose hypothesis supported by the largest number of inliers").
  bool msac_scoring = true;
  uint64_t ransac_seed = 0;  // RANSAC is deterministic per query for a seed
  // Beyond the paper, off by default (no measurable gain, docs/BENCHMARKS.md):
  bool local_optimization = false;  // LO-RANSAC in both RANSAC stages
  // Beyond the paper, on by default because measured to help (docs/BENCHMARKS.md: castle median
  // 14 cm -> 1.2 cm with known intrinsics); false is the paper's plain final RANSAC pose, whose
  // inlier count then gives the >= 12 verdict.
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
  // Beyond the paper, unknown focal: a step > 1 also runs step 9 as P3P RANSAC over a grid of
  // the focal range above (neighbours a factor focal_grid_step apart, at most
  // focal_grid_iterations samples) and takes its pose when it has more inliers than P4Pf's
  // (+ PFL); 0 = off. Set by the lowered-alpha retry (LocalizerOptions).
  double focal_grid_step = 0.0;
  uint32_t focal_grid_iterations = 0;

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

inline constexpr uint32_t kMaxIntraQueryThreads = 16;

// Beyond the paper (issue 15): how pose priors are used. Without a prior the pipeline is the
// paper's.
struct PriorOptions {
  // A prior-restricted attempt that does not localize is retried as the global search (and the
  // result says so); false answers with the restricted attempt's failure.
  bool fallback_to_global = true;
  // LocalizeStream: the last localized frame's camera centre becomes the next frame's prior with
  // radius stream_radius_m + stream_radius_growth_m_per_s x (seconds since that frame), capped
  // at stream_max_radius_m.
  double stream_radius_m = 20.0;
  double stream_radius_growth_m_per_s = 10.0;
  double stream_max_radius_m = 500.0;
  // Step 2 inside the prior's region: tau may grow by up to this many bits for points a kept
  // image sees, while the region's matches stay within the whole map's count at tau
  // (filtering/prior_region_matching.h); 0 = the global search's tau everywhere. The cap only:
  // the budget decides how far tau grows (docs/LOCALIZER.md "Pose priors").
  uint32_t hamming_slack = 8;
  // true: the restricted attempt runs at tau first and only a failed one runs again with the
  // slack (a localizable query pays nothing for it); false: the slack from the first attempt.
  bool slack_on_failure_only = true;
  // Step 2 inside the prior's region only: the restricted attempts match the points the kept
  // images see and no others, so the ratio test and every later stage work on the region's
  // candidates (a local map); false: the whole map's matches up to tau, as the global search.
  bool region_matching = false;

  Status Validate() const;
  bool operator==(const PriorOptions&) const = default;
};

struct LocalizerOptions {
  CascadeOptions cascade;
  PoseStageOptions pose;
  PriorOptions prior;
  FocalMode focal_mode = FocalMode::kAuto;
  UnknownFocalPrincipalPoint principal_point = UnknownFocalPrincipalPoint::kFromIntrinsics;
  // Deviation: coarse cells searched per query descriptor when quantizing (step 1). The map's
  // descriptors were assigned with BuildOptions::build_coarse_probes (4); ours searches 2 for
  // speed, the `paper` preset the same 4 as the map (the paper assigns both the same way).
  uint32_t coarse_probes = 2;
  // Beyond the paper, with cascade.min_feature_confident > 0: true, steps 5-11 run first at the
  // paper's alpha and, only when that fails to localize and fewer than min_feature_confident
  // matches reached alpha, again at the lowered alpha (the query's steps 1-4 are not repeated);
  // false, at the lowered alpha from the start. CascadeDiagnostics::lowered_alpha_retry.
  bool lower_alpha_on_failure_only = true;
  // Beyond the paper: the aux RANSAC's iteration cap (step 9) in that lowered-alpha retry; 0 keeps
  // pose.auxiliary_ransac_iterations. The retry's selection holds fewer correct matches (P4Pf
  // draws an all-inlier sample with probability w^4: 0.2 % at w = 21 %), and early stopping
  // (ransac_confidence) still ends a clean selection after a handful of samples.
  uint32_t lowered_alpha_auxiliary_ransac_iterations = 10000;
  // Beyond the paper: with an unknown focal, the lowered-alpha retry's step 9 also runs P3P over
  // a focal grid (PoseStageOptions::focal_grid_step, _iterations) and keeps whichever of it and
  // P4Pf has more inliers; step 0 = P4Pf only (the paper's solver). The retry's selection holds
  // few correct matches (6 of 82 at track length 2, noise 0.14): a correct triple is ~20x likelier
  // than a correct quadruple. 1.2 keeps every focal within 10 % of a grid node; 3,000 samples
  // over its 21 nodes (0.3-10 x the image size) cost about the retry's 10,000 P4Pf samples.
  double lowered_alpha_focal_grid_step = 1.2;
  uint32_t lowered_alpha_focal_grid_iterations = 3000;
  // Speed only (same result): threads one query's quantization, embedding and matching are split
  // over (descriptors in contiguous chunks), for latency when cores are idle; 1 = the calling
  // thread only. The server raises it per request when its queue is empty (docs/SERVER.md).
  uint32_t intra_query_threads = 1;
  // Speed only (same words, hence the same result): how step 1's integer search re-ranks the
  // candidates of its int8 pass at 1/128 precision (index/quantizer.h Int8Search): 0 = query by
  // query, one kernel call per step (the quantizer before), 1 = the words' row selection in one
  // AVX-512 call, 2 = a second int8 pass over every panel, no bound, 3 = on centroids that are
  // all integers (cpfloc build --integer-centroids) one int8 pass with exact integer scores, on
  // any other centroids 1.
  uint32_t quantizer_search = 3;
  // Request limits (validation, not the method).
  uint32_t max_features = 100000;
  uint32_t max_image_dimension = 100000;
  // Diagnostics only (no effect on the pose): fill LocalizationResult::pose_trace.
  bool record_pose_trace = false;

  Status Validate() const;

  // Presets of METHOD.md's table: "dubrovnik" (default; also "robotcar"), "aachen", "sf0"; and
  // "paper": the Dubrovnik parameters with every deviation switch at the paper's behaviour
  // (PaperPreset()).
  static StatusOr<LocalizerOptions> Preset(std::string_view name);
  // The paper as published, with its authors' code where the paper is silent: the ratio tests
  // with the authors' h = 0 guards, fixed 1000 RANSAC iterations in both stages, most-inlier
  // hypotheses, no de-duplication, the lower median for an even PFL count, no refinement (the
  // >= 12 verdict on the final RANSAC pose), the map's coarse probes for the query. The
  // authors' image distance rule (24) stays off: at tau = 19 every vote has h <= 19, so it
  // cannot skip an image.
  static LocalizerOptions PaperPreset();
  static std::span<const std::string_view> PresetNames();
};

}  // namespace cpfloc
