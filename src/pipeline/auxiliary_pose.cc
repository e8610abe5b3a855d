#include "pipeline/auxiliary_pose.h"

#include <algorithm>

#include "pipeline/principal_focal_length.h"

namespace cpfloc {

namespace {

// The aux pose of one RANSAC run; false (and `failure` recorded) when it found none.
bool TakeRansacResult(const AbsolutePoseResult& aux, double focal, const char* failure,
                      AuxiliaryPose* result) {
  result->iterations = aux.stats.iterations;
  result->lo_runs = aux.stats.num_lo_runs;
  if (!aux.success) {
    result->failure_reason = failure;
    return false;
  }
  result->success = true;
  result->cam_from_local = aux.cam_from_world;
  result->focal = focal;
  result->num_inliers = aux.num_inliers;
  return true;
}

}  // namespace

RansacOptions PoseStageRansacOptions(const PoseStageOptions& options, uint32_t iterations) {
  RansacOptions ransac;
  ransac.max_iterations = iterations;
  ransac.confidence = std::min(options.ransac_confidence, 1.0 - 1e-12);
  if (options.ransac_confidence >= 1.0) ransac.min_iterations = iterations;
  ransac.seed = options.ransac_seed;
  ransac.enable_local_optimization = options.local_optimization;
  ransac.scoring = options.msac_scoring ? RansacScoring::kMsac : RansacScoring::kInlierCount;
  return ransac;
}

RansacOptions AuxiliaryRansacOptions(const PoseStageOptions& options) {
  RansacOptions ransac = PoseStageRansacOptions(options, options.auxiliary_ransac_iterations);
  ransac.deduplicate_hypotheses = options.deduplicate_hypotheses;
  return ransac;
}

StatusOr<AuxiliaryPose> EstimateAuxiliaryPose(std::span<const Eigen::Vector2d> points2d,
                                              std::span<const Eigen::Vector3d> points3d,
                                              std::span<const uint32_t> keypoint_ids,
                                              std::optional<double> known_focal,
                                              double max_image_dimension,
                                              const PoseStageOptions& options,
                                              const PoseConstraint* constraint) {
  AuxiliaryPose result;
  RansacOptions ransac = AuxiliaryRansacOptions(options);
  const size_t sample_size = known_focal ? 3 : 4;
  if (points2d.size() < sample_size) {
    result.failure_reason = "auxiliary pose: " + std::to_string(points2d.size()) +
                            " selected matches, need at least " + std::to_string(sample_size);
    return result;
  }
  if (known_focal) {
    CPFLOC_ASSIGN_OR_RETURN(const AbsolutePoseResult aux,
                            EstimateAbsolutePose(points2d, points3d, *known_focal, ransac,
                                                 options.auxiliary_inlier_threshold_px,
                                                 keypoint_ids, constraint));
    TakeRansacResult(aux, *known_focal, "auxiliary pose: RANSAC found no pose with inliers", &result);
    return result;
  }

  P4PfOptions p4pf;
  CPFLOC_ASSIGN_OR_RETURN(const auto focal_range, options.FocalRangePx(max_image_dimension));
  p4pf.min_focal = focal_range.first;
  p4pf.max_focal = focal_range.second;
  ransac.num_hypotheses_to_keep = options.principal_focal_length ? options.pfl_num_hypotheses : 1;
  ransac.keep_best_hypothesis_per_sample = options.pfl_one_hypothesis_per_sample;
  if (options.principal_focal_length) {
    ransac.min_iterations = std::max<size_t>(
        ransac.min_iterations,
        std::min(options.pfl_min_iterations, options.auxiliary_ransac_iterations));
  }
  CPFLOC_ASSIGN_OR_RETURN(AbsolutePoseResult aux,
                          EstimateAbsolutePoseUnknownFocal(points2d, points3d, p4pf, ransac,
                                                           options.auxiliary_inlier_threshold_px,
                                                           keypoint_ids, constraint));
  const bool p4pf_found =
      TakeRansacResult(aux, aux.focal, "auxiliary pose: P4Pf RANSAC found no pose with inliers", &result);
  if (p4pf_found && options.principal_focal_length) {
    const PoseHypothesis* principal = PrincipalFocalHypothesis(
        aux.hypotheses, options.pfl_inlier_ratio, options.pfl_num_hypotheses,
        options.pfl_lower_median ? EvenMedian::kLower : EvenMedian::kMoreInliers);
    if (principal != nullptr) {
      result.cam_from_local = principal->cam_from_world;
      result.focal = principal->focal;
      result.num_inliers = principal->num_inliers;
    }
    result.hypotheses = std::move(aux.hypotheses);
  }
  if (options.focal_grid_step > 1.0) {
    const std::vector<double> focals =
        GeometricFocalGrid(focal_range.first, focal_range.second, options.focal_grid_step);
    CPFLOC_ASSIGN_OR_RETURN(
        const AbsolutePoseResult grid,
        EstimateAbsolutePoseFocalGrid(points2d, points3d, focals,
                                      PoseStageRansacOptions(options, options.focal_grid_iterations),
                                      options.auxiliary_inlier_threshold_px, keypoint_ids, constraint));
    result.focal_grid_iterations = grid.stats.iterations;
    result.lo_runs += grid.stats.num_lo_runs;
    if (grid.success && grid.num_inliers > result.num_inliers) {
      result.success = true;
      result.failure_reason.clear();
      result.cam_from_local = grid.cam_from_world;
      result.focal = grid.focal;
      result.num_inliers = grid.num_inliers;
      result.focal_grid = true;
    }
  }
  return result;
}

}  // namespace cpfloc
