// Where each reconstruction of a map made of several goes: the first keeps its frame, every
// further one is translated along +x past the scenes placed before it, so that no two scenes'
// bounding boxes come closer than a gap (`cpfloc build --scene-gap`).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace cpfloc {

// The translation to add to the world coordinates of a scene whose bounding box is `scene` so
// that its box starts `gap_m` beyond `placed` (the union of the boxes placed so far, already
// translated) along +x, centred on `placed` in y and z. Since every placed box ends at or before
// placed.max().x(), the moved scene is at least gap_m from each of them. An empty `placed`
// (the first scene) gives zero.
Eigen::Vector3d PlaceBeside(const Eigen::AlignedBox3d& placed, const Eigen::AlignedBox3d& scene,
                            double gap_m);

// Smallest distance between two boxes (0 when they touch or overlap).
double BoxDistance(const Eigen::AlignedBox3d& a, const Eigen::AlignedBox3d& b);

}  // namespace cpfloc
