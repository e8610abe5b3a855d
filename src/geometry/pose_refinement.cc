#include "geometry/pose_refinement.h"
#include "geometry/pose_refinement_internal.h"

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

namespace refinement_internal {

double TransformAndCost(std::span<const Eigen::Vector2d> points2d,
                        std::span<const Eigen::Vector3d> points3d, std::span<const size_t> indices,
                        const CameraPose& pose, double focal, RobustLoss loss, double loss_scale,
                        std::vector<UsedResidual>* residuals) {
  const double c2 = loss_scale * loss_scale;
  const size_t count = indices.empty() ? std::min(points2d.size(), points3d.size()) : indices.size();
  residuals->clear();
  double cost = 0.0;
  // Cauchy: the sum of log(1 + s / c2) is taken as the log of their running product, one log per
  // ~1e100 of product instead of one per point (the log was a third of the refinement's time).
  const bool cauchy = loss == RobustLoss::kCauchy;
  double product = 1.0;
  for (size_t k = 0; k < count; ++k) {
    const size_t i = indices.empty() ? k : indices[k];
    if (i >= points2d.size() || i >= points3d.size()) continue;
    const Eigen::Vector3d cam = pose.Transform(points3d[i]);
    if (!(cam.z() > 1e-12)) continue;
    const Eigen::Vector2d r = focal * cam.head<2>() / cam.z() - points2d[i];
    const double squared = r.squaredNorm();
    residuals->push_back({cam.x(), cam.y(), cam.z(), r.x(), r.y(), squared});
    if (!cauchy) {
      cost += Loss(loss, c2, squared);
      continue;
    }
    const double factor = 1.0 + squared / c2;
    if (factor > 1e100 || !std::isfinite(factor)) {
      cost += c2 * std::log1p(squared / c2);
      continue;
    }
    product *= factor;
    if (product > 1e100) {
      cost += c2 * std::log(product);
      product = 1.0;
    }
  }
  if (cauchy) cost += c2 * std::log(product);
  return cost;
}

WeightSums AccumulateNormalEquations(std::span<const UsedResidual> residuals,
                                     const Eigen::Vector3d& pivot, double focal, RobustLoss loss,
                                     double loss_scale, bool refine_focal,
                                     Eigen::Matrix<double, 7, 7>* hessian,
                                     Eigen::Matrix<double, 7, 1>* gradient) {
  const double c2 = loss_scale * loss_scale;
  // The Jacobian of a residual is (f / z) [u0; u1] with (a, b, c) = cam - pivot, n = (x, y) / z:
  //   u0 = (-n_x b, c + n_x a, -b, 1, 0, -n_x, x),  u1 = (-c - n_y b, n_y a, a, 0, 1, -n_y, y)
  // (rotation about the pivot, translation, log f). Only the upper triangle is summed, and the
  // constant 0 / 1 entries are folded by hand: this is the refinement's innermost loop.
  double h[7][7] = {};
  double g[7] = {};
  double weighted_squares = 0.0, weights = 0.0;
  for (const UsedResidual& e : residuals) {
    const double inv_z = 1.0 / e.z;
    const double nx = e.x * inv_z, ny = e.y * inv_z;
    const double a = e.x - pivot.x(), b = e.y - pivot.y(), c = e.z - pivot.z();
    const double weight = LossWeight(loss, c2, e.squared);
    const double scale = focal * inv_z;
    const double ws2 = weight * scale * scale;
    const double wr0 = weight * scale * e.r0, wr1 = weight * scale * e.r1;
    const double u0[3] = {-nx * b, c + nx * a, -b};
    const double u1[3] = {-c - ny * b, ny * a, a};
    // Rotation block (0..2) and its coupling to the translation (3..5) and log f (6).
    for (int i = 0; i < 3; ++i) {
      for (int j = i; j < 3; ++j) h[i][j] += ws2 * (u0[i] * u0[j] + u1[i] * u1[j]);
      h[i][3] += ws2 * u0[i];
      h[i][4] += ws2 * u1[i];
      h[i][5] -= ws2 * (u0[i] * nx + u1[i] * ny);
      g[i] += wr0 * u0[i] + wr1 * u1[i];
    }
    h[3][3] += ws2;
    h[3][5] -= ws2 * nx;
    h[4][4] += ws2;
    h[4][5] -= ws2 * ny;
    h[5][5] += ws2 * (nx * nx + ny * ny);
    g[3] += wr0;
    g[4] += wr1;
    g[5] -= wr0 * nx + wr1 * ny;
    if (refine_focal) {
      for (int i = 0; i < 3; ++i) h[i][6] += ws2 * (u0[i] * e.x + u1[i] * e.y);
      h[3][6] += ws2 * e.x;
      h[4][6] += ws2 * e.y;
      h[5][6] -= ws2 * (nx * e.x + ny * e.y);
      h[6][6] += ws2 * (e.x * e.x + e.y * e.y);
      g[6] += wr0 * e.x + wr1 * e.y;
    }
    weighted_squares += weight * e.squared;
    weights += weight;
  }
  for (int i = 0; i < 7; ++i) {
    (*gradient)(i) = g[i];
    for (int j = i; j < 7; ++j) (*hessian)(i, j) = (*hessian)(j, i) = h[i][j];
  }
  return {weighted_squares, weights};
}

}  // namespace refinement_internal

PoseRefinementSummary RefinePose(std::span<const Eigen::Vector2d> points2d,
                                 std::span<const Eigen::Vector3d> points3d,
                                 std::span<const size_t> indices,
                                 const PoseRefinementOptions& options, CameraPose* cam_from_world,
                                 double* focal) {
  using refinement_internal::UsedResidual;
  PoseRefinementSummary summary;
  const int num_params = options.refine_focal ? 7 : 6;
  const bool use_prior = options.refine_focal && options.focal_prior > 0.0 &&
                         options.focal_prior_relative_sigma > 0.0;
  const double log_prior = use_prior ? std::log(options.focal_prior) : 0.0;
  double prior_weight = 0.0;  // pixel variance / relative sigma^2, fixed from the start residuals

  // The used correspondences at a pose (camera-frame point, residual), and their robust cost.
  // Each LM step transforms the points once: the residuals of an accepted candidate are those
  // the next normal equations are built from.
  const auto evaluate = [&](const CameraPose& pose, double f, std::vector<UsedResidual>* residuals) {
    double cost = refinement_internal::TransformAndCost(points2d, points3d, indices, pose, f,
                                                        options.loss, options.loss_scale, residuals);
    if (use_prior) cost += prior_weight * std::pow(std::log(f) - log_prior, 2);
    return cost;
  };
  // Normal equations at (pose, f) about `pivot`, the used points' centroid in the camera frame
  // (the transformed world centroid: the transform is affine); returns the weighted residual
  // variance per axis.
  Eigen::Vector3d world_centroid = Eigen::Vector3d::Zero();
  const auto normal_equations = [&](const CameraPose& pose, double f,
                                    std::span<const UsedResidual> residuals, Matrix7d* hessian,
                                    Vector7d* gradient, Eigen::Vector3d* pivot) {
    *pivot = pose.Transform(world_centroid);
    const auto [weighted_squares, weights] = refinement_internal::AccumulateNormalEquations(
        residuals, *pivot, f, options.loss, options.loss_scale, options.refine_focal, hessian,
        gradient);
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
  std::vector<UsedResidual> residuals, candidate_residuals;
  double cost = evaluate(pose, f, &residuals);
  summary.num_used = residuals.size();
  if (summary.num_used * 2 < static_cast<size_t>(num_params)) return summary;
  for (const UsedResidual& e : residuals) world_centroid += Eigen::Vector3d(e.x, e.y, e.z);
  world_centroid = pose.rotation.transpose() *
                   (world_centroid / static_cast<double>(summary.num_used) - pose.translation);
  if (use_prior) {
    std::vector<double> squares;
    squares.reserve(residuals.size());
    for (const UsedResidual& e : residuals) squares.push_back(e.squared);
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
    if (!current) variance = normal_equations(pose, f, residuals, &hessian, &gradient, &pivot);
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
      const double candidate_cost = evaluate(candidate, candidate_f, &candidate_residuals);
      if (std::isfinite(candidate_cost) && candidate_residuals.size() == summary.num_used &&
          candidate_cost < cost) {
        current = false;
        residuals.swap(candidate_residuals);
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
  if (!current) variance = normal_equations(pose, f, residuals, &hessian, &gradient, &pivot);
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
