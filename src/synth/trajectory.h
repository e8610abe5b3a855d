// Query sequences for `cpfloc synth --trajectory` (issue 15): a camera moving round one block of
// the synthetic city on a loop in the street, facing the façades.
#pragma once

#include <Eigen/Core>

#include "synth/city_layout.h"
#include "synth/random.h"
#include "synth/synth_options.h"

namespace cpfloc::synth {

// Where a loop at `offset_m` outside `block`'s footprint is after `s_m` metres (counter-
// clockwise from the footprint's min corner, wrapping), and the yaw that faces the block from
// there (the inward normal of the side it is on).
struct LoopPoint {
  Eigen::Vector2d xy = Eigen::Vector2d::Zero();
  double facing_yaw = 0.0;
};
LoopPoint PointOnBlockLoop(const Block& block, double offset_m, double s_m);

// Frame `frame` of the trajectory (options.trajectory != kNone): the block and the start on its
// loop drawn from `path_rng` state (the same for every frame), the sway from `frame_rng`.
CameraView TrajectoryView(const CityLayout& layout, const SynthOptions& options, uint64_t frame,
                          Rng path_rng, Rng& frame_rng);

}  // namespace cpfloc::synth
