// Minimal absolute-pose problems under the conditions that break solvers: near-planar scenes,
// narrow fields of view far away, pixel noise. Shared by the solver stress tests, the OpenGV
// comparison and the solver benchmark.
#pragma once

#include <algorithm>
#include <cmath>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "geometry/camera_pose.h"
#include "geometry/synthetic.h"

namespace cpfloc::testing {

struct StressCondition {
  std::string name;
  double relief = -1.0;        // > 0: points on a plane, offset by +-relief x extent off it
  double fov_degrees = 62.0;   // horizontal field of view of a 1000 px wide image
  double min_depth = 2.0, max_depth = 10.0;  // metres from the camera
  double noise_px = 0.0;       // Gaussian pixel noise (standard deviation)
};

constexpr double kStressImageWidth = 1000.0;

inline double StressFocal(const StressCondition& c) {
  return 0.5 * kStressImageWidth / std::tan(0.5 * c.fov_degrees * M_PI / 180.0);
}

// The conditions of the stress tests (issue 11): relief 1e-2 ... 1e-5, fields of view 6-17 deg
// at 50-500 m, pixel noise 0.5-2 px (the last two groups at a 62 deg field of view).
inline std::vector<StressCondition> StressConditions() {
  std::vector<StressCondition> c;
  for (double relief : {1e-2, 1e-3, 1e-4, 1e-5}) {
    StressCondition s;
    s.name = "relief " + std::to_string(relief).substr(0, 7);
    s.relief = relief;
    s.min_depth = 4.0;
    s.max_depth = 8.0;
    c.push_back(s);
  }
  for (double fov : {6.0, 10.0, 17.0}) {
    StressCondition s;
    s.name = "fov " + std::to_string(static_cast<int>(fov)) + " deg, 50-500 m";
    s.fov_degrees = fov;
    s.min_depth = 50.0;
    s.max_depth = 500.0;
    c.push_back(s);
  }
  for (double noise : {0.5, 1.0, 2.0}) {
    StressCondition s;
    s.name = "noise " + std::to_string(noise).substr(0, 3) + " px";
    s.noise_px = noise;
    c.push_back(s);
  }
  return c;
}

struct StressProblem {
  CameraPose truth;
  double focal = 0.0;
  double scene_depth = 0.0;  // mean depth of the points (scale of position errors)
  std::vector<Eigen::Vector3d> points3d;
  std::vector<Eigen::Vector2d> points2d;  // centred pixels, with noise
};

// `num_points` correspondences of one random camera under condition `c`; every point projects
// inside the image (within 0.9 of the half-width, square image).
inline StressProblem MakeStressProblem(const StressCondition& c, int num_points,
                                       std::mt19937_64& rng) {
  std::uniform_real_distribution<double> unit(-1.0, 1.0), zero_one(0.0, 1.0);
  std::normal_distribution<double> noise(0.0, 1.0);
  StressProblem p;
  p.focal = StressFocal(c);
  const double half_tan = 0.9 * 0.5 * kStressImageWidth / p.focal;
  p.truth = RandomPose(rng);
  std::vector<Eigen::Vector3d> cam_points;
  if (c.relief > 0.0) {
    // A plane through a point at mid depth, tilted by up to 50 deg; the points cover the view.
    const double depth = 0.5 * (c.min_depth + c.max_depth);
    const Eigen::Vector3d centre(0.0, 0.0, depth);
    Eigen::Vector3d normal(0.8 * unit(rng), 0.8 * unit(rng), 1.0);
    normal.normalize();
    const Eigen::Vector3d u = normal.unitOrthogonal(), v = normal.cross(u);
    const double extent = half_tan * depth * 0.8;
    while (static_cast<int>(cam_points.size()) < num_points) {
      const Eigen::Vector3d x = centre + extent * (unit(rng) * u + unit(rng) * v) +
                                c.relief * extent * unit(rng) * normal;
      if (x.z() <= 0.1 || std::abs(x.x() / x.z()) > half_tan || std::abs(x.y() / x.z()) > half_tan) continue;
      cam_points.push_back(x);
    }
  } else {
    for (int i = 0; i < num_points; ++i) {
      const double z = c.min_depth + (c.max_depth - c.min_depth) * zero_one(rng);
      cam_points.emplace_back(unit(rng) * half_tan * z, unit(rng) * half_tan * z, z);
    }
  }
  double depth_sum = 0.0;
  for (const Eigen::Vector3d& x : cam_points) {
    depth_sum += x.z();
    p.points3d.push_back(p.truth.rotation.transpose() * (x - p.truth.translation));
    p.points2d.push_back(p.focal * x.head<2>() / x.z() +
                         c.noise_px * Eigen::Vector2d(noise(rng), noise(rng)));
  }
  p.scene_depth = depth_sum / cam_points.size();
  return p;
}

struct PoseErrors {
  double rotation_deg = INFINITY;
  double position_relative = INFINITY;  // camera centre error / scene depth
  double focal_relative = INFINITY;
  double Worst(bool with_focal) const {
    return std::max({rotation_deg / 180.0 * M_PI, position_relative,
                     with_focal ? focal_relative : 0.0});
  }
};

inline PoseErrors ErrorsOf(const StressProblem& p, const CameraPose& pose, double focal) {
  PoseErrors e;
  const Eigen::AngleAxisd delta(pose.rotation * p.truth.rotation.transpose());
  e.rotation_deg = std::abs(delta.angle()) * 180.0 / M_PI;
  e.position_relative = (pose.center() - p.truth.center()).norm() / p.scene_depth;
  e.focal_relative = std::abs(focal - p.focal) / p.focal;
  if (!std::isfinite(e.rotation_deg) || !std::isfinite(e.position_relative)) return PoseErrors();
  return e;
}

inline double Quantile(std::vector<double> values, double q) {
  if (values.empty()) return INFINITY;
  std::sort(values.begin(), values.end());
  return values[std::min(values.size() - 1, static_cast<size_t>(q * (values.size() - 1) + 0.5))];
}

}  // namespace cpfloc::testing
