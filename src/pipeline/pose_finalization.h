// The end of every localization, shared by the CPF localizer and the full-descriptor baseline:
// the optional refine / re-select rounds on the final inliers, and the pose expressed in the
// model's world frame.
#pragma once

#include <span>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "geometry/camera_pose.h"
#include "geometry/pose_refinement.h"
#include "pipeline/localization_result.h"
#include "pipeline/localizer_options.h"

namespace cpfloc {

// Refines the pose (and the focal when `refine_focal`) on `inliers`, re-selects the inliers of
// all correspondences under the refined pose with the final threshold, and repeats while the
// inlier set changes (at most options.refinement_rounds times): a focal that was a few percent
// off at RANSAC time left true matches outside the threshold. With `refine_focal`, the options'
// focal prior (when set) joins the refinement's cost. Returns the last refinement's uncertainty.
PoseUncertainty RefineAndReselectInliers(std::span<const Eigen::Vector2d> points2d,
                              std::span<const Eigen::Vector3d> points3d,
                              const PoseStageOptions& options, bool refine_focal,
                              CameraPose* cam_from_local, double* focal,
                              std::vector<size_t>* inliers);

// Fills the result's pose from a pose of the local frame (world minus `origin`, the frame the
// model stores its points in): cam_from_world (qw >= 0), camera centre and focal.
void SetWorldPose(const CameraPose& cam_from_local, const double origin[3], double focal,
                  LocalizationResult* result);

// The refinement's uncertainty into the result (focal and depth sigmas; 0 when not valid).
void SetPoseUncertainty(const PoseUncertainty& uncertainty, LocalizationResult* result);

// A query that stops at some stage: success false, `reason`, and the time spent so far; returns
// a copy of the result (what a localizer answers).
LocalizationResult Failed(std::string reason, double total_ms, LocalizationResult* result);

// The verdict of METHOD.md step 11: localized with >= min_inliers final inliers; otherwise a
// failure reason naming `stage` and the count.
void SetInlierVerdict(size_t min_inliers, const char* stage, LocalizationResult* result);

}  // namespace cpfloc
