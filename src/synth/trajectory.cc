#include "synth/trajectory.h"

#include <cmath>
#include <numbers>

namespace cpfloc::synth {
namespace {
constexpr double kDegree = std::numbers::pi / 180.0;
}  // namespace

LoopPoint PointOnBlockLoop(const Block& block, double offset_m, double s_m) {
  const Eigen::Vector2d lo = block.min - Eigen::Vector2d::Constant(offset_m);
  const Eigen::Vector2d hi = block.max + Eigen::Vector2d::Constant(offset_m);
  const double width = hi.x() - lo.x(), depth = hi.y() - lo.y();
  const double perimeter = 2 * (width + depth);
  double s = std::fmod(s_m, perimeter);
  if (s < 0) s += perimeter;
  LoopPoint point;
  // Sides in order: south (y = lo, facing +y), east (x = hi, facing -x), north, west.
  if (s < width) {
    point.xy = {lo.x() + s, lo.y()};
    point.facing_yaw = std::numbers::pi / 2;
  } else if ((s -= width) < depth) {
    point.xy = {hi.x(), lo.y() + s};
    point.facing_yaw = std::numbers::pi;
  } else if ((s -= depth) < width) {
    point.xy = {hi.x() - s, hi.y()};
    point.facing_yaw = -std::numbers::pi / 2;
  } else {
    s -= width;
    point.xy = {lo.x(), hi.y() - s};
    point.facing_yaw = 0.0;
  }
  return point;
}

CameraView TrajectoryView(const CityLayout& layout, const SynthOptions& options, uint64_t frame,
                          Rng path_rng, Rng& frame_rng) {
  const auto& blocks = layout.blocks();
  const Block& block = blocks[path_rng.UniformIndex(blocks.size())];
  const double start = path_rng.Uniform(0.0, 1000.0);
  const double s = start + static_cast<double>(frame) * options.EffectiveTrajectorySpeed() /
                               options.trajectory_fps;
  const bool phone = options.trajectory == SynthTrajectory::kPhone;
  // A car keeps to the road 7 m from the façades with a steady side camera, looking 15 degrees
  // ahead; a pedestrian walks 4 m from them and the phone sways (yaw, pitch, roll, height).
  const double offset = phone ? 4.0 : 7.0;
  const LoopPoint point = PointOnBlockLoop(block, offset, s);
  const double ahead = phone ? 0.0 : -15.0 * kDegree;  // travel is counter-clockwise
  const double yaw_sway = phone ? 8.0 : 1.0, pitch_sway = phone ? 4.0 : 0.5, roll_sway = phone ? 3.0 : 0.5;
  const double height = phone ? frame_rng.Uniform(1.3, 1.6) : 1.5;
  const double yaw = point.facing_yaw + ahead + frame_rng.Uniform(-yaw_sway, yaw_sway) * kDegree;
  const double pitch = (5.0 + frame_rng.Uniform(-pitch_sway, pitch_sway)) * kDegree;
  const double roll = frame_rng.TruncatedNormal(3.0) * roll_sway / 3.0 * kDegree;
  return layout.MakeView(Eigen::Vector3d(point.xy.x(), point.xy.y(), height), yaw, pitch, roll);
}

}  // namespace cpfloc::synth
