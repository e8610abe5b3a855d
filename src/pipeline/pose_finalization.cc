#include "pipeline/pose_finalization.h"

#include <string>
#include <utility>

#include "geometry/absolute_pose_estimators.h"
#include "geometry/pose_refinement.h"

namespace cpfloc {

PoseUncertainty RefineAndReselectInliers(std::span<const Eigen::Vector2d> points2d,
                                         std::span<const Eigen::Vector3d> points3d,
                                         const PoseStageOptions& options, bool refine_focal,
                                         CameraPose* cam_from_local, double* focal,
                                         std::vector<size_t>* inliers) {
  PoseRefinementOptions refinement;
  refinement.refine_focal = refine_focal;
  if (refine_focal && options.focal_prior_px > 0.0) {
    refinement.focal_prior = options.focal_prior_px;
    refinement.focal_prior_relative_sigma = options.focal_prior_relative_sigma;
  }
  const double squared_threshold =
      options.final_inlier_threshold_px * options.final_inlier_threshold_px;
  PoseUncertainty uncertainty;
  for (uint32_t round = 0; round < options.refinement_rounds; ++round) {
    uncertainty =
        RefinePose(points2d, points3d, *inliers, refinement, cam_from_local, focal).uncertainty;
    const size_t previous = inliers->size();
    inliers->clear();
    for (size_t i = 0; i < points2d.size(); ++i) {
      if (SquaredReprojectionError(*cam_from_local, *focal, points2d[i], points3d[i]) <
          squared_threshold) {
        inliers->push_back(i);
      }
    }
    if (inliers->size() == previous || inliers->size() < 4) break;
  }
  return uncertainty;
}

void SetWorldPose(const CameraPose& cam_from_local, const double origin[3], double focal,
                  LocalizationResult* result) {
  // X_local = X - origin, so t_world = t_local - R * origin.
  const Eigen::Vector3d origin_vector(origin[0], origin[1], origin[2]);
  const Eigen::Matrix3d& rotation = cam_from_local.rotation;
  const Eigen::Vector3d translation = cam_from_local.translation - rotation * origin_vector;
  result->cam_from_world_rotation = Eigen::Quaterniond(rotation).normalized();
  if (result->cam_from_world_rotation.w() < 0) result->cam_from_world_rotation.coeffs() *= -1.0;
  result->cam_from_world_translation = translation;
  result->camera_center = -rotation.transpose() * translation;
  result->focal_length = focal;
}

void SetPoseUncertainty(const PoseUncertainty& uncertainty, LocalizationResult* result) {
  result->focal_stddev_px = uncertainty.valid ? uncertainty.focal_stddev : 0.0;
  result->depth_stddev_m = uncertainty.valid ? uncertainty.axial_stddev : 0.0;
  result->pose.refinement_pixel_sigma = uncertainty.valid ? uncertainty.pixel_sigma : 0.0;
  result->pose.focal_depth_correlation = uncertainty.valid ? uncertainty.focal_axial_correlation : 0.0;
}

LocalizationResult Failed(std::string reason, double total_ms, LocalizationResult* result) {
  result->success = false;
  result->failure_reason = std::move(reason);
  result->pose.total_ms = total_ms;
  return *result;
}

void SetInlierVerdict(size_t min_inliers, const char* stage, LocalizationResult* result) {
  result->success = result->num_inliers >= min_inliers;
  if (!result->success) {
    result->failure_reason = std::string(stage) + ": " + std::to_string(result->num_inliers) +
                             " inliers, need at least " + std::to_string(min_inliers);
  }
}

}  // namespace cpfloc
