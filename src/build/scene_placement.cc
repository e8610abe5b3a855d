#include "build/scene_placement.h"

namespace cpfloc {

Eigen::Vector3d PlaceBeside(const Eigen::AlignedBox3d& placed, const Eigen::AlignedBox3d& scene,
                            double gap_m) {
  if (placed.isEmpty() || scene.isEmpty()) return Eigen::Vector3d::Zero();
  Eigen::Vector3d offset = placed.center() - scene.center();
  offset.x() = placed.max().x() + gap_m - scene.min().x();
  return offset;
}

double BoxDistance(const Eigen::AlignedBox3d& a, const Eigen::AlignedBox3d& b) {
  const Eigen::Vector3d separation =
      (b.min() - a.max()).cwiseMax(a.min() - b.max()).cwiseMax(0.0);
  return separation.norm();
}

}  // namespace cpfloc
