#include "geometry/pose_refinement.h"

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include <Eigen/Dense>

namespace cpfloc {
namespace {

// rho(s) and rho'(s) of the squared residual s.
double Loss(RobustLoss loss, double c2, double s) {
  switch (loss) {
    case RobustLoss::kTrivial:
      return s;
    case RobustLoss::kHuber:
      return s <= c2 ? s : 2.0 * std::sqrt(c2 * s) - c2;
    case RobustLoss::kCauchy:
      return c2 * std::log1p(s / c2);
  }
  return s;
}

double LossWeight(RobustLoss loss, double c2, double s) {
  switch (loss) {
    case RobustLoss::kTrivial:
      return 1.0;
    case RobustLoss::kHuber:
      return s <= c2 ? 1.0 : std::sqrt(c2 / s);
    case RobustLoss::kCauchy:
      return 1.0 / (1.0 + s / c2);
  }
  return 1.0;
}

Eigen::Matrix3d Skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d m;
  m << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return m;
}

Eigen::Matrix3d ExpSo3(const Eigen::Vector3d& omega) {
  const double angle = omega.norm();
  if (angle < 1e-12) return Eigen::Matrix3d::Identity() + Skew(omega);
  return Eigen::AngleAxisd(angle, omega / angle).toRotationMatrix();
}

}  // namespace

Status PoseRefinementOptions::Validate() const {
  if (max_iterations < 0) {
    return InvalidArgumentError("PoseRefinementOptions.max_iterations = " +
                                std::to_string(max_iterations) + " must be >= 0");
  }
  if (!(loss_scale > 0.0) || !std::isfinite(loss_scale)) {
    return InvalidArgumentError("PoseRefinementOptions.loss_scale = " + std::to_string(loss_scale) +
                                " must be finite and > 0");
  }
  if (!(step_tolerance_sigmas > 0.0) || !std::isfinite(step_tolerance_sigmas)) {
    return InvalidArgumentError("PoseRefinementOptions.step_tolerance_sigmas = " +
                                std::to_string(step_tolerance_sigmas) + " must be finite and > 0");
  }
  if (focal_prior < 0.0 || !std::isfinite(focal_prior) || focal_prior_relative_sigma < 0.0 ||
      !std::isfinite(focal_prior_relative_sigma) ||
      ((focal_prior > 0.0) != (focal_prior_relative_sigma > 0.0))) {
    return InvalidArgumentError("PoseRefinementOptions.focal_prior = " + std::to_string(focal_prior) +
                                ", focal_prior_relative_sigma = " +
                                std::to_string(focal_prior_relative_sigma) +
                                ": both 0 (no prior) or both finite and > 0");
  }
  return Status::Ok();
}

namespace {

using Matrix7d = Eigen::Matrix<double, 7, 7>;
using Vector7d = Eigen::Matrix<double, 7, 1>;

// Squared residuals of a 2D Gaussian with per-axis variance s2 follow s2 * chi2(2), whose
// median is 2 ln 2.
constexpr double kChi2TwoDofMedian = 1.3862943611198906;

}  // namespace

PoseRefinementSummary RefinePose(std::span<const Eigen::Vector2d> points2d,
                                 std::span<const Eigen::Vector3d> points3d,
                                 std::span<const size_t> indices,
                                 const PoseRefinementOptions& options, CameraPose* cam_from_world,
                                 double* focal) {
  PoseRefinementSummary summary;
  const size_t count = indices.empty() ? std::min(points2d.size(), points3d.size()) : indices.size();
  const auto index_at = [&](size_t k) { return indices.empty() ? k : indices[k]; };
  const double c2 = options.loss_scale * options.loss_scale;
  const int num_params = options.refine_focal ? 7 : 6;
  const bool use_prior = options.refine_focal && options.focal_prior > 0.0 &&
                         options.focal_prior_relative_sigma > 0.0;
  const double log_prior = use_prior ? std::log(options.focal_prior) : 0.0;
  double prior_weight = 0.0;  // pixel variance / relative sigma^2, fixed from the start residuals

  // Visits the used correspondences: fn(camera-frame point, residual, index).
  const auto for_each_used = [&](const CameraPose& pose, double f, auto&& fn) {
    for (size_t k = 0; k < count; ++k) {
      const size_t i = index_at(k);
      if (i >= points2d.size() || i >= points3d.size()) continue;
      const Eigen::Vector3d cam = pose.Transform(points3d[i]);
      if (!(cam.z() > 1e-12)) continue;
      fn(cam, Eigen::Vector2d(f * cam.head<2>() / cam.z() - points2d[i]));
    }
  };
  const auto cost_of = [&](const CameraPose& pose, double f, size_t* used) {
    double cost = 0.0;
    size_t n = 0;
    for_each_used(pose, f, [&](const Eigen::Vector3d&, const Eigen::Vector2d& r) {
      cost += Loss(options.loss, c2, r.squaredNorm());
      ++n;
    });
    if (used) *used = n;
    if (use_prior) cost += prior_weight * std::pow(std::log(f) - log_prior, 2);
    return cost;
  };
  // Normal equations at (pose, f) about `pivot`, the used points' centroid in the camera frame
  // (the transformed world centroid: the transform is affine); returns the weighted residual
  // variance per axis.
  Eigen::Vector3d world_centroid = Eigen::Vector3d::Zero();
  const auto normal_equations = [&](const CameraPose& pose, double f, Matrix7d* hessian,
                                    Vector7d* gradient, Eigen::Vector3d* pivot) {
    *pivot = pose.Transform(world_centroid);
    hessian->setZero();
    gradient->setZero();
    double weighted_squares = 0.0, weights = 0.0;
    for_each_used(pose, f, [&](const Eigen::Vector3d& cam, const Eigen::Vector2d& r) {
      const double inv_z = 1.0 / cam.z();
      const Eigen::Vector2d normalized = cam.head<2>() * inv_z;
      const double weight = LossWeight(options.loss, c2, r.squaredNorm());
      Eigen::Matrix<double, 2, 3> d_proj;
      d_proj << f * inv_z, 0, -f * normalized.x() * inv_z, 0, f * inv_z, -f * normalized.y() * inv_z;
      Eigen::Matrix<double, 2, 7> jacobian = Eigen::Matrix<double, 2, 7>::Zero();
      // cam = Exp(omega) (cam0 - pivot) + pivot + dt: d cam / d omega = -[cam0 - pivot]_x.
      jacobian.block<2, 3>(0, 0) = -d_proj * Skew(cam - *pivot);
      jacobian.block<2, 3>(0, 3) = d_proj;
      if (options.refine_focal) jacobian.col(6) = f * normalized;  // d / d log f
      hessian->noalias() += weight * jacobian.transpose() * jacobian;
      gradient->noalias() += weight * jacobian.transpose() * r;
      weighted_squares += weight * r.squaredNorm();
      weights += weight;
    });
    if (use_prior) {
      (*hessian)(6, 6) += prior_weight;
      (*gradient)(6) += prior_weight * (std::log(f) - log_prior);
    }
    // A fixed focal: the 7th unknown is pinned (identity row), so that one fixed-size 7 x 7 solve
    // serves both cases and its step is 0.
    if (!options.refine_focal) (*hessian)(6, 6) = 1.0;
    // Per axis: 2 residuals per point, num_params estimated (weights ~ effective points).
    return weighted_squares / std::max(1.0, 2.0 * weights - num_params);
  };

  CameraPose pose = *cam_from_world;
  double f = *focal;
  std::vector<double> squares;  // for the prior's pixel variance only
  double cost = 0.0;
  for_each_used(pose, f, [&](const Eigen::Vector3d& cam, const Eigen::Vector2d& r) {
    if (use_prior) squares.push_back(r.squaredNorm());
    cost += Loss(options.loss, c2, r.squaredNorm());
    world_centroid += cam;
    ++summary.num_used;
  });
  if (summary.num_used * 2 < static_cast<size_t>(num_params)) return summary;
  world_centroid = pose.rotation.transpose() *
                   (world_centroid / static_cast<double>(summary.num_used) - pose.translation);
  if (use_prior) {
    std::nth_element(squares.begin(), squares.begin() + squares.size() / 2, squares.end());
    const double variance = std::max(squares[squares.size() / 2] / kChi2TwoDofMedian, 1e-4);
    prior_weight = variance / (options.focal_prior_relative_sigma * options.focal_prior_relative_sigma);
    cost += prior_weight * std::pow(std::log(f) - log_prior, 2);
  }
  summary.initial_cost = summary.final_cost = cost;
  if (!std::isfinite(cost)) return summary;

  const double tolerance2 = options.step_tolerance_sigmas * options.step_tolerance_sigmas;
  double damping = 1e-4;
  Matrix7d hessian;
  Vector7d gradient;
  Eigen::Vector3d pivot;
  double variance = 0.0;
  bool current = false;  // hessian, gradient, pivot and variance are those of (pose, f)
  for (int iteration = 0; iteration < options.max_iterations; ++iteration) {
    variance = normal_equations(pose, f, &hessian, &gradient, &pivot);
    current = true;
    // The undamped Gauss-Newton step still to go, in standard deviations of the estimate:
    // step^T (H / variance) step = -g^T step / variance.
    const Eigen::LDLT<Matrix7d> gauss_newton(hessian);
    if (gauss_newton.info() == Eigen::Success && gauss_newton.vectorD().minCoeff() > 0.0) {
      const Vector7d step = gauss_newton.solve(-gradient);
      const double to_go = -gradient.dot(step) / std::max(variance, 1e-12);
      if (std::isfinite(to_go) && to_go < tolerance2) {
        summary.converged = true;
        break;
      }
    }
    summary.iterations = iteration + 1;
    bool accepted = false;
    for (int attempt = 0; attempt < 10 && !accepted; ++attempt) {
      Matrix7d h = hessian;
      for (int d = 0; d < num_params; ++d) h(d, d) += damping * std::max(h(d, d), 1e-9);
      const Vector7d step = h.ldlt().solve(-gradient);
      if (!step.allFinite()) {
        damping *= 10.0;
        continue;
      }
      const Eigen::Matrix3d turn = ExpSo3(step.head<3>());
      CameraPose candidate;
      candidate.rotation = turn * pose.rotation;
      candidate.translation = turn * (pose.translation - pivot) + pivot + step.segment<3>(3);
      const double candidate_f = options.refine_focal ? f * std::exp(step[6]) : f;
      size_t used = 0;
      const double candidate_cost = cost_of(candidate, candidate_f, &used);
      if (std::isfinite(candidate_cost) && used == summary.num_used && candidate_cost < cost) {
        current = false;
        pose = candidate;
        f = candidate_f;
        cost = candidate_cost;
        damping = std::max(damping / 10.0, 1e-12);
        accepted = true;
      } else {
        damping *= 10.0;
      }
    }
    if (!accepted) {
      summary.converged = true;  // no step lowers the cost: at the minimum to numerical precision
      break;
    }
  }
  summary.final_cost = cost;
  *cam_from_world = pose;
  *focal = f;

  // Uncertainty at the solution (the normal equations of the last iteration when it converged).
  PoseUncertainty& u = summary.uncertainty;
  if (!current) variance = normal_equations(pose, f, &hessian, &gradient, &pivot);
  const Eigen::LDLT<Matrix7d> ldlt(hessian);
  if (ldlt.info() != Eigen::Success || !(ldlt.vectorD().minCoeff() > 0.0)) return summary;
  const Matrix7d covariance = variance * ldlt.solve(Matrix7d::Identity());
  if (!covariance.allFinite()) return summary;
  // Camera centre C = -R^T t moves by -R^T (dt + [pivot]_x omega); along the optical axis
  // (R^T e_z): -(dt_z + pivot_x omega_y - pivot_y omega_x).
  Vector7d axial;
  axial << pivot.y(), -pivot.x(), 0.0, 0.0, 0.0, -1.0, 0.0;
  const double axial_variance = axial.dot(covariance * axial);
  u.valid = true;
  u.pixel_sigma = std::sqrt(variance);
  u.axial_stddev = std::sqrt(std::max(axial_variance, 0.0));
  if (options.refine_focal) {
    u.focal_stddev = f * std::sqrt(std::max(covariance(6, 6), 0.0));
    const double denominator = std::sqrt(std::max(axial_variance * covariance(6, 6), 1e-300));
    u.focal_axial_correlation = covariance.row(6).dot(axial) / denominator;
  }
  return summary;
}

}  // namespace cpfloc
