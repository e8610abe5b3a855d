// METHOD.md step 9: the auxiliary pose, by RANSAC on the QSR selection: P4Pf and the principal
// focal length when the focal is unknown (the paper's setting), P3P with a known focal.
#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "geometry/absolute_pose_estimators.h"
#include "geometry/camera_pose.h"
#include "geometry/pose_constraint.h"
#include "geometry/ransac/ransac.h"
#include "pipeline/localizer_options.h"
#include "util/status.h"

namespace cpfloc {

struct AuxiliaryPose {
  bool success = false;
  std::string failure_reason;  // when !success: too few matches, or no pose with inliers
  CameraPose cam_from_local;   // the model's local frame (world minus its origin)
  double focal = 0.0;          // the known focal, or f: the principal focal length
  size_t num_inliers = 0;      // of the chosen hypothesis
  size_t iterations = 0;       // RANSAC samples drawn
  size_t lo_runs = 0;          // LO-RANSAC refinements
  // Unknown focal with PoseStageOptions::focal_grid_step: the grid's samples, and whether its
  // pose (more inliers than P4Pf's) is the one chosen.
  size_t focal_grid_iterations = 0;
  bool focal_grid = false;
  // Unknown focal with PFL: the hypotheses PFL chose from, most inliers first.
  std::vector<PoseHypothesis> hypotheses;
};

// What both RANSAC stages (steps 9 and 11) share: `iterations`, early stopping (or the paper's
// fixed count at ransac_confidence 1), seed, LO and scoring.
RansacOptions PoseStageRansacOptions(const PoseStageOptions& options, uint32_t iterations);

// The RANSAC options of step 9 (without the PFL additions, which depend on the focal mode).
RansacOptions AuxiliaryRansacOptions(const PoseStageOptions& options);

// points2d: centred pixels (undistorted when the camera is known); points3d: the same matches'
// points in the local frame; keypoint_ids: each match's query keypoint (a keypoint matched to
// several points is never sampled twice in one minimal sample), or empty. `known_focal`: P3P
// with it; none: P4Pf with a focal in options.FocalRangePx(max_image_dimension), then PFL when
// enabled. A query that yields no pose is success == false; errors are invalid inputs only.
// `constraint` (a pose prior, optional): hypotheses it rules out are never chosen.
StatusOr<AuxiliaryPose> EstimateAuxiliaryPose(std::span<const Eigen::Vector2d> points2d,
                                              std::span<const Eigen::Vector3d> points3d,
                                              std::span<const uint32_t> keypoint_ids,
                                              std::optional<double> known_focal,
                                              double max_image_dimension,
                                              const PoseStageOptions& options,
                                              const PoseConstraint* constraint = nullptr);

}  // namespace cpfloc
