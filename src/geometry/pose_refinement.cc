#include "geometry/pose_refinement.h"

#include <cmath>
#include <string>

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
  return Status::Ok();
}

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

  const auto cost_of = [&](const CameraPose& pose, double f, size_t* used) {
    double cost = 0.0;
    size_t n = 0;
    for (size_t k = 0; k < count; ++k) {
      const size_t i = index_at(k);
      if (i >= points2d.size() || i >= points3d.size()) continue;
      const Eigen::Vector3d cam = pose.Transform(points3d[i]);
      if (!(cam.z() > 1e-12)) continue;
      const Eigen::Vector2d r = f * cam.head<2>() / cam.z() - points2d[i];
      cost += Loss(options.loss, c2, r.squaredNorm());
      ++n;
    }
    if (used) *used = n;
    return cost;
  };

  CameraPose pose = *cam_from_world;
  double f = *focal;
  double cost = cost_of(pose, f, &summary.num_used);
  summary.initial_cost = summary.final_cost = cost;
  if (summary.num_used * 2 < static_cast<size_t>(num_params) || !std::isfinite(cost)) return summary;

  double damping = 1e-4;
  Eigen::Matrix<double, 7, 7> hessian;
  Eigen::Matrix<double, 7, 1> gradient;
  for (int iteration = 0; iteration < options.max_iterations; ++iteration) {
    summary.iterations = iteration + 1;
    hessian.setZero();
    gradient.setZero();
    for (size_t k = 0; k < count; ++k) {
      const size_t i = index_at(k);
      if (i >= points2d.size() || i >= points3d.size()) continue;
      const Eigen::Vector3d rotated = pose.rotation * points3d[i];
      const Eigen::Vector3d cam = rotated + pose.translation;
      if (!(cam.z() > 1e-12)) continue;
      const double inv_z = 1.0 / cam.z();
      const Eigen::Vector2d normalized = cam.head<2>() * inv_z;
      const Eigen::Vector2d r = f * normalized - points2d[i];
      const double weight = LossWeight(options.loss, c2, r.squaredNorm());
      Eigen::Matrix<double, 2, 3> d_proj;
      d_proj << f * inv_z, 0, -f * normalized.x() * inv_z, 0, f * inv_z, -f * normalized.y() * inv_z;
      Eigen::Matrix<double, 2, 7> jacobian = Eigen::Matrix<double, 2, 7>::Zero();
      // cam = Exp(omega) R X + t: d cam / d omega = -[R X]_x, d cam / d t = I.
      jacobian.block<2, 3>(0, 0) = -d_proj * Skew(rotated);
      jacobian.block<2, 3>(0, 3) = d_proj;
      if (options.refine_focal) jacobian.col(6) = f * normalized;  // d / d log f
      hessian.noalias() += weight * jacobian.transpose() * jacobian;
      gradient.noalias() += weight * jacobian.transpose() * r;
    }
    bool accepted = false;
    for (int attempt = 0; attempt < 10 && !accepted; ++attempt) {
      Eigen::MatrixXd h = hessian.topLeftCorner(num_params, num_params);
      for (int d = 0; d < num_params; ++d) h(d, d) += damping * std::max(h(d, d), 1e-9);
      const Eigen::VectorXd step = h.ldlt().solve(-gradient.head(num_params));
      if (!step.allFinite()) {
        damping *= 10.0;
        continue;
      }
      CameraPose candidate;
      candidate.rotation = ExpSo3(step.head<3>()) * pose.rotation;
      candidate.translation = pose.translation + step.segment<3>(3);
      const double candidate_f = options.refine_focal ? f * std::exp(step[6]) : f;
      size_t used = 0;
      const double candidate_cost = cost_of(candidate, candidate_f, &used);
      if (std::isfinite(candidate_cost) && used == summary.num_used && candidate_cost < cost) {
        const double improvement = (cost - candidate_cost) / std::max(cost, 1e-300);
        pose = candidate;
        f = candidate_f;
        cost = candidate_cost;
        damping = std::max(damping / 10.0, 1e-9);
        accepted = true;
        if (improvement < options.relative_cost_tolerance) iteration = options.max_iterations;
      } else {
        damping *= 10.0;
      }
    }
    if (!accepted) break;
  }
  summary.final_cost = cost;
  *cam_from_world = pose;
  *focal = f;
  return summary;
}

}  // namespace cpfloc
