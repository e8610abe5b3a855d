// METHOD.md step 11: the final pose, P3P RANSAC with the focal f on the geometry-filtered
// matches; and, beyond the paper, its robust refinement with re-selected inliers.
#pragma once

#include <cstddef>
#include <span>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "geometry/camera_pose.h"
#include "geometry/pose_constraint.h"
#include "geometry/pose_refinement.h"
#include "geometry/ransac/ransac.h"
#include "pipeline/localizer_options.h"
#include "util/status.h"

namespace cpfloc {

struct FinalPose {
  bool success = false;
  std::string failure_reason;  // when !success
  CameraPose cam_from_local;
  double focal = 0.0;
  std::vector<size_t> inliers;  // indices into the correspondences, ascending
  size_t iterations = 0;        // RANSAC samples drawn
  size_t lo_runs = 0;           // LO-RANSAC refinements
  PoseUncertainty uncertainty;  // of the refinement (valid == false without one or when rejected)
};

// The RANSAC options of step 11 (also the full-descriptor baseline's single pose stage).
RansacOptions FinalRansacOptions(const PoseStageOptions& options);

// P3P RANSAC with `focal` and the final inlier threshold; keypoint_ids as in
// EstimateAuxiliaryPose. A query with no pose is success == false; errors are invalid inputs
// only. `constraint` (a pose prior, optional): hypotheses it rules out are never chosen.
StatusOr<FinalPose> EstimateFinalPose(std::span<const Eigen::Vector2d> points2d,
                                      std::span<const Eigen::Vector3d> points3d,
                                      std::span<const uint32_t> keypoint_ids, double focal,
                                      const PoseStageOptions& options,
                                      const PoseConstraint* constraint = nullptr);

struct RefinementResult {
  bool kept = false;       // the refined pose replaced the RANSAC one
  std::string rejection;   // when !kept: why the RANSAC pose was kept
};

// Beyond the paper (options.refine_final_pose): robust refinement of the pose (and of the focal
// when `refine_focal`) on its inliers, re-selecting the inliers under the refined pose, with its
// uncertainty. A refined focal outside the P4Pf focal range (options.FocalRangePx) is rejected:
// `pose` keeps the RANSAC pose, focal and inliers. Errors: an invalid focal range only.
StatusOr<RefinementResult> RefineFinalPose(std::span<const Eigen::Vector2d> points2d,
                                           std::span<const Eigen::Vector3d> points3d, bool refine_focal,
                                           double max_image_dimension, const PoseStageOptions& options,
                                           FinalPose* pose);

}  // namespace cpfloc
