#include "pipeline/geometry_filter.h"

#include <algorithm>

#include "geometry/absolute_pose_estimators.h"

namespace cpfloc {

GeometryFilterResult FilterByGeometry(const CameraPose& auxiliary_cam_from_local, double focal,
                                      std::span<const Eigen::Vector2d> points2d,
                                      std::span<const Eigen::Vector3d> points3d,
                                      const PoseStageOptions& options) {
  GeometryFilterResult result;
  const double theta_squared =
      options.geometry_filter_threshold_px * options.geometry_filter_threshold_px;
  const size_t count = std::min(points2d.size(), points3d.size());
  for (size_t i = 0; i < count; ++i) {
    if (SquaredReprojectionError(auxiliary_cam_from_local, focal, points2d[i], points3d[i]) <
        theta_squared) {
      result.kept.push_back(static_cast<uint32_t>(i));
    }
  }
  result.success = result.kept.size() >= std::max<size_t>(3, options.min_inliers);
  if (!result.success) {
    result.failure_reason = "geometry filter: " + std::to_string(result.kept.size()) +
                            " matches within " +
                            std::to_string(options.geometry_filter_threshold_px) +
                            " px of the auxiliary pose, need at least " +
                            std::to_string(options.min_inliers);
  }
  return result;
}

}  // namespace cpfloc
