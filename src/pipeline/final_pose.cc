#include "pipeline/final_pose.h"


#include "geometry/absolute_pose_estimators.h"
#include "pipeline/auxiliary_pose.h"
#include "pipeline/pose_finalization.h"

namespace cpfloc {

RansacOptions FinalRansacOptions(const PoseStageOptions& options) {
  return PoseStageRansacOptions(options, options.final_ransac_iterations);
}

StatusOr<FinalPose> EstimateFinalPose(std::span<const Eigen::Vector2d> points2d,
                                      std::span<const Eigen::Vector3d> points3d,
                                      std::span<const uint32_t> keypoint_ids, double focal,
                                      const PoseStageOptions& options,
                                      const PoseConstraint* constraint) {
  CPFLOC_ASSIGN_OR_RETURN(AbsolutePoseResult estimated,
                          EstimateAbsolutePose(points2d, points3d, focal,
                                               FinalRansacOptions(options),
                                               options.final_inlier_threshold_px, keypoint_ids,
                                               constraint));
  FinalPose result;
  result.iterations = estimated.stats.iterations;
  result.lo_runs = estimated.stats.num_lo_runs;
  if (!estimated.success) {
    result.failure_reason = constraint != nullptr
                                ? "final pose: RANSAC found no pose with inliers within the prior"
                                : "final pose: RANSAC found no pose with inliers";
    return result;
  }
  result.success = true;
  result.cam_from_local = estimated.cam_from_world;
  result.focal = focal;
  result.inliers = std::move(estimated.inlier_indices);
  return result;
}

StatusOr<RefinementResult> RefineFinalPose(std::span<const Eigen::Vector2d> points2d,
                                           std::span<const Eigen::Vector3d> points3d, bool refine_focal,
                                           double max_image_dimension, const PoseStageOptions& options,
                                           FinalPose* pose) {
  FinalPose refined = *pose;
  refined.uncertainty = RefineAndReselectInliers(points2d, points3d, options, refine_focal,
                                                 &refined.cam_from_local, &refined.focal, &refined.inliers);
  RefinementResult result;
  if (refine_focal) {
    CPFLOC_ASSIGN_OR_RETURN(const auto focal_range, options.FocalRangePx(max_image_dimension));
    const auto [min_focal, max_focal] = focal_range;
    if (!(refined.focal >= min_focal && refined.focal <= max_focal)) {
      result.rejection = "refined focal " + std::to_string(refined.focal) +
                         " px is outside the focal range [" + std::to_string(min_focal) + ", " +
                         std::to_string(max_focal) + "]";
      return result;
    }
  }
  *pose = std::move(refined);
  result.kept = true;
  return result;
}

}  // namespace cpfloc
