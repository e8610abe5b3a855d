// METHOD.md step 10: the geometry-wise filter. The visibility-wise pool M^{d(k1)} is reduced to
// the matches whose reprojection error under the auxiliary pose is below theta.
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "geometry/camera_pose.h"
#include "pipeline/localizer_options.h"

namespace cpfloc {

struct GeometryFilterResult {
  // Enough matches for the final pose: at least max(3, min_inliers).
  bool success = false;
  std::string failure_reason;  // when !success
  std::vector<uint32_t> kept;  // indices into the pool, ascending
};

// points2d / points3d: the pool's correspondences (centred pixels, local-frame points).
// Kept: squared pixel error < theta^2 (points behind the camera are not kept).
GeometryFilterResult FilterByGeometry(const CameraPose& auxiliary_cam_from_local, double focal,
                                      std::span<const Eigen::Vector2d> points2d,
                                      std::span<const Eigen::Vector3d> points3d,
                                      const PoseStageOptions& options);

}  // namespace cpfloc
