#include "pipeline/location_prior.h"

#include <cmath>
#include <cstdio>
#include <utility>
#include <numbers>
#include <string>

namespace cpfloc {
namespace {

constexpr double kMaxRadiusM = 1e7;
constexpr double kQuaternionNormTolerance = 1e-3;

std::string Num(double v) {
  if (std::isnan(v)) return "NaN";
  char buffer[32];
  std::snprintf(buffer, sizeof(buffer), "%.9g", v);
  return buffer;
}

template <size_t N>
bool AllFinite(const std::array<double, N>& values) {
  for (double v : values) {
    if (!std::isfinite(v)) return false;
  }
  return true;
}

template <size_t N>
double Norm(const std::array<double, N>& values) {
  double sum = 0;
  for (double v : values) sum += v * v;
  return std::sqrt(sum);
}

Eigen::Vector3d Unit(const std::array<double, 3>& v) {
  return Eigen::Vector3d(v[0], v[1], v[2]).normalized();
}

}  // namespace

Status ValidateLocationPrior(const LocationPrior& prior, const std::string& field) {
  if (!AllFinite(prior.position)) {
    return InvalidArgumentError(field + ".position is (" + Num(prior.position[0]) + ", " +
                                Num(prior.position[1]) + ", " + Num(prior.position[2]) +
                                "); must be finite");
  }
  if (!std::isfinite(prior.radius_m) || !(prior.radius_m > 0.0) || prior.radius_m > kMaxRadiusM) {
    return InvalidArgumentError(field + ".radius_m is " + Num(prior.radius_m) + "; must be in (0, " +
                                Num(kMaxRadiusM) + "] metres");
  }
  if (prior.cam_from_world_rotation) {
    const double norm = Norm(*prior.cam_from_world_rotation);
    if (!AllFinite(*prior.cam_from_world_rotation) ||
        std::abs(norm - 1.0) > kQuaternionNormTolerance) {
      return InvalidArgumentError(field + ".cam_from_world_rotation has norm " + Num(norm) +
                                  "; must be a unit quaternion (norm 1 +- " +
                                  Num(kQuaternionNormTolerance) + ")");
    }
    if (prior.gravity_camera || prior.gravity_world) {
      return InvalidArgumentError(field + ": give cam_from_world_rotation or gravity, not both");
    }
  }
  if (prior.gravity_camera.has_value() != prior.gravity_world.has_value()) {
    return InvalidArgumentError(field + (prior.gravity_camera ? ".gravity_world" : ".gravity_camera") +
                                " is missing; gravity needs both directions");
  }
  if (prior.gravity_camera) {
    for (const auto& [name, v] : {std::pair{".gravity_camera", *prior.gravity_camera},
                                  std::pair{".gravity_world", *prior.gravity_world}}) {
      const double norm = Norm(v);
      if (!AllFinite(v) || !(norm > 1e-9)) {
        return InvalidArgumentError(field + name + " has length " + Num(norm) +
                                    "; must be a finite non-zero direction");
      }
    }
  }
  if (prior.has_orientation()) {
    if (!std::isfinite(prior.max_angle_deg) || !(prior.max_angle_deg > 0.0) ||
        prior.max_angle_deg > 180.0) {
      return InvalidArgumentError(field + ".max_angle_deg is " + Num(prior.max_angle_deg) +
                                  "; must be in (0, 180] degrees");
    }
  }
  return Status::Ok();
}

PoseConstraint ToPoseConstraint(const LocationPrior& prior, const double origin[3]) {
  PoseConstraint constraint;
  constraint.centre = Eigen::Vector3d(prior.position[0] - origin[0], prior.position[1] - origin[1],
                                      prior.position[2] - origin[2]);
  constraint.radius = prior.radius_m;
  constraint.max_angle_rad = prior.max_angle_deg * std::numbers::pi / 180.0;
  if (prior.cam_from_world_rotation) {
    const auto& q = *prior.cam_from_world_rotation;
    constraint.cam_from_world_rotation = Eigen::Quaterniond(q[0], q[1], q[2], q[3]).normalized();
  } else if (prior.gravity_camera) {
    constraint.gravity_world = Unit(*prior.gravity_world);
    constraint.gravity_camera = Unit(*prior.gravity_camera);
  }
  return constraint;
}

}  // namespace cpfloc
