// A pose prior sent with a query (issue 15): where the camera roughly is (GPS, the previous
// frame, odometry), in the model's world frame, optionally with its rotation or the direction of
// gravity. The localizer votes only for map images whose centres lie within the radius and
// rejects RANSAC poses that contradict the prior (docs/LOCALIZER.md "Pose priors").
#pragma once

#include <array>
#include <optional>

#include "geometry/pose_constraint.h"
#include "util/status.h"

namespace cpfloc {

struct LocationPrior {
  std::array<double, 3> position{0, 0, 0};  // camera centre, the model's world frame
  double radius_m = 0.0;                    // > 0
  // Optional: the camera's cam_from_world rotation (unit quaternion qw qx qy qz) ...
  std::optional<std::array<double, 4>> cam_from_world_rotation;
  // ... or only gravity: the world's down direction (`gravity_world`, e.g. (0, 0, -1) for a
  // z-up map) as seen in the camera frame (`gravity_camera`, e.g. from an accelerometer).
  std::optional<std::array<double, 3>> gravity_camera;
  std::optional<std::array<double, 3>> gravity_world;
  // The tolerance of either: degrees in (0, 180].
  double max_angle_deg = 0.0;

  bool has_orientation() const { return cam_from_world_rotation || gravity_camera; }
};

// InvalidArgument naming the field (prefix `field`, e.g. "prior"), its value and the limit: a
// non-finite position, a radius not in (0, 1e7] m, a quaternion whose norm is not 1 +- 1e-3, a
// gravity vector of zero length or given without the other one, a rotation and gravity both
// given, an angle tolerance not in (0, 180] when an orientation is given.
Status ValidateLocationPrior(const LocationPrior& prior, const std::string& field = "prior");

// The prior as a RANSAC constraint in the model's local frame (world minus `origin`).
PoseConstraint ToPoseConstraint(const LocationPrior& prior, const double origin[3]);

}  // namespace cpfloc
