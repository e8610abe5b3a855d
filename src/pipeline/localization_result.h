// What one localization returns: the pose, how sure it is, and why (per-stage counts and times).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <string>
#include <vector>

#include "filtering/cascade_diagnostics.h"
#include "geometry/camera_pose.h"

namespace cpfloc {

struct PoseDiagnostics {
  bool focal_known = false;
  size_t auxiliary_inliers = 0;           // step 9: inliers of the auxiliary pose
  size_t auxiliary_iterations = 0;
  size_t auxiliary_lo_runs = 0;           // step 9: LO-RANSAC refinements (local_optimization)
  double principal_focal_length = 0;      // step 9: f (the PFL focal, or the known one)
  std::vector<double> pfl_hypothesis_focals;     // step 9: the hypotheses behind the PFL choice
  std::vector<size_t> pfl_hypothesis_inliers;
  // Step 9 ran a second time on its selection undistorted with the first pass's f (unknown
  // focal, the request's distortion, PoseStageOptions::pfl_undistort_selection) and that pass's
  // pose is the auxiliary pose.
  bool auxiliary_undistorted = false;
  // Step 9 in the lowered-alpha retry with an unknown focal (LocalizerOptions::
  // lowered_alpha_focal_grid_step): the focal grid's samples, and whether its pose was chosen.
  size_t auxiliary_focal_grid_iterations = 0;
  bool auxiliary_focal_grid = false;
  size_t num_geometry_filtered = 0;       // step 10: pool matches within theta of the aux pose
  size_t final_iterations = 0;
  size_t final_lo_runs = 0;               // step 11: LO-RANSAC refinements
  size_t final_inliers = 0;               // step 11 (after the refinement when it ran)
  bool refined = false;                   // the refinement ran and its pose was kept
  std::string refinement_rejection;       // it ran and was rejected: why (RANSAC pose kept)
  // The refinement's uncertainty (0 without one): the residuals' pixel sigma per axis, and the
  // correlation of the focal with the camera centre along the optical axis (near +-1: the focal
  // trades against the distance, the pose is depth-ambiguous).
  double refinement_pixel_sigma = 0;
  double focal_depth_correlation = 0;
  double quantization_ms = 0;             // step 1: nearest visual words
  double embedding_ms = 0;                // step 1: Hamming signatures
  // The all-zero descriptor scan and the centring / undistortion of the keypoints the pose
  // stages read (before step 9, and again with the estimated focal for an unknown one).
  double keypoints_ms = 0;
  double auxiliary_pose_ms = 0;
  double geometry_filter_ms = 0;
  double final_pose_ms = 0;
  double refinement_ms = 0;
  double total_ms = 0;
};

// Diagnostics only (LocalizerOptions::record_pose_trace, off by default): what the pose stages
// computed on the way, so that a pose error can be traced to its stage (for instance the final
// P3P re-run with another focal on the same matches: tests/pipeline/paper_focal_diagnosis_test.cc).
// Poses are in the model's local frame, X_local = X_world - local_origin.
struct PoseStageTrace {
  bool recorded = false;
  Eigen::Vector3d local_origin = Eigen::Vector3d::Zero();
  CameraPose auxiliary_cam_from_local;               // step 9's pose (with focal f)
  std::vector<CameraPose> pfl_hypothesis_poses;      // parallel to PoseDiagnostics' PFL focals
  // Step 9's (first pass's) input: the QSR selection, keypoints centred (not undistorted when
  // the focal is unknown) in pixels, points in the local frame.
  std::vector<Eigen::Vector2d> auxiliary_points2d;
  std::vector<Eigen::Vector3d> auxiliary_points3d;
  std::vector<uint32_t> auxiliary_keypoint_ids;
  // Step 11's input: the geometry-filtered matches, keypoints centred (and undistorted with f
  // when the request carries a distortion) in pixels, points in the local frame.
  std::vector<Eigen::Vector2d> final_points2d;
  std::vector<Eigen::Vector3d> final_points3d;
  std::vector<uint32_t> final_keypoint_ids;
};

// What a pose prior did (issue 15); all false / 0 for a query without one.
struct PriorDiagnostics {
  bool given = false;             // the query carried a prior
  bool used = false;              // the answer comes from the prior-restricted attempt
  size_t images_kept = 0;         // map images whose centres lie within the radius
  bool matched_no_image = false;  // no map image within the radius (a prior off the map)
  bool slack_retry = false;       // the restricted attempt at tau failed and ran again with step
                                  // 2's slack (PriorOptions::slack_on_failure_only)
  bool fell_back = false;         // the restricted attempt failed; the answer is the global search's
  std::string restricted_failure; // when fell_back or !used: why the restricted attempt failed
  double restricted_ms = 0;       // the failed restricted attempts' time when it fell back (in
                                  // PoseDiagnostics::total_ms)
};

struct LocalizationResult {
  bool success = false;        // final pose with >= min_inliers inliers
  std::string failure_reason;  // when !success: which stage stopped it and why
  Eigen::Quaterniond cam_from_world_rotation = Eigen::Quaterniond::Identity();
  Eigen::Vector3d cam_from_world_translation = Eigen::Vector3d::Zero();
  Eigen::Vector3d camera_center = Eigen::Vector3d::Zero();  // world frame
  double focal_length = 0;     // pixels
  // 1-sigma uncertainties from the refinement's covariance (0: not estimated, e.g. no
  // refinement): of the focal when it was estimated, and of the camera centre along the optical
  // axis (metres). A large depth sigma against the scene's distance flags a depth-ambiguous
  // pose (narrow field of view, focal traded against distance).
  double focal_stddev_px = 0;
  double depth_stddev_m = 0;
  size_t num_inliers = 0;
  std::vector<uint32_t> inlier_query_indices;  // keypoint indices of the final inliers
  std::vector<uint32_t> inlier_point_ids;      // their model point ids
  CascadeDiagnostics cascade;
  PoseDiagnostics pose;
  PriorDiagnostics prior;
  PoseStageTrace pose_trace;  // empty unless LocalizerOptions::record_pose_trace
};

}  // namespace cpfloc
