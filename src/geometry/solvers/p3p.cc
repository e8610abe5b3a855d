#include "geometry/solvers/p3p.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Dense>

#include "geometry/solvers/polynomial.h"

namespace cpfloc {
namespace {

// Depth equations Q_ij(l) = l_i^2 + l_j^2 - 2 b_ij l_i l_j = a_ij, polished by Gauss-Newton.
void RefineDepths(const double b12, const double b13, const double b23, const double a12,
                  const double a13, const double a23, Eigen::Vector3d* depths) {
  Eigen::Vector3d& l = *depths;
  for (int iteration = 0; iteration < 5; ++iteration) {
    const Eigen::Vector3d residual(l[0] * l[0] + l[1] * l[1] - 2.0 * b12 * l[0] * l[1] - a12,
                                   l[0] * l[0] + l[2] * l[2] - 2.0 * b13 * l[0] * l[2] - a13,
                                   l[1] * l[1] + l[2] * l[2] - 2.0 * b23 * l[1] * l[2] - a23);
    if (residual.lpNorm<Eigen::Infinity>() < 1e-15 * (a12 + a13 + a23)) break;
    Eigen::Matrix3d jacobian;
    jacobian << 2.0 * (l[0] - b12 * l[1]), 2.0 * (l[1] - b12 * l[0]), 0.0,
        2.0 * (l[0] - b13 * l[2]), 0.0, 2.0 * (l[2] - b13 * l[0]),
        0.0, 2.0 * (l[1] - b23 * l[2]), 2.0 * (l[2] - b23 * l[1]);
    const double det = jacobian.determinant();
    if (!std::isfinite(det) || std::abs(det) < 1e-14 * std::pow(l.squaredNorm(), 1.5)) break;
    const Eigen::Vector3d step = jacobian.inverse() * residual;
    if (!step.allFinite()) break;
    l -= step;
  }
}

}  // namespace

int SolveP3P(const Eigen::Vector3d bearings[3], const Eigen::Vector3d points[3],
             std::vector<CameraPose>* poses) {
  poses->clear();
  for (int i = 0; i < 3; ++i) {
    if (!bearings[i].allFinite() || !points[i].allFinite()) return 0;
  }
  Eigen::Vector3d y[3];
  for (int i = 0; i < 3; ++i) {
    const double norm = bearings[i].norm();
    if (!(norm > 0.0)) return 0;
    y[i] = bearings[i] / norm;
  }
  // Coincident bearings make the depth equations rank deficient.
  constexpr double kMinBearingSine = 1e-9;
  if (y[0].cross(y[1]).norm() < kMinBearingSine || y[0].cross(y[2]).norm() < kMinBearingSine ||
      y[1].cross(y[2]).norm() < kMinBearingSine) {
    return 0;
  }
  const Eigen::Vector3d d12 = points[0] - points[1];
  const Eigen::Vector3d d13 = points[0] - points[2];
  const Eigen::Vector3d d23 = points[1] - points[2];
  const double raw_a12 = d12.squaredNorm(), raw_a13 = d13.squaredNorm(), raw_a23 = d23.squaredNorm();
  const Eigen::Vector3d world_normal = d12.cross(d13);
  if (!(world_normal.squaredNorm() > 1e-20 * raw_a12 * raw_a13)) return 0;  // collinear points

  // Work with distances scaled to O(1); the depths are scaled back at the end.
  const double scale = std::max({raw_a12, raw_a13, raw_a23});
  const double a12 = raw_a12 / scale, a13 = raw_a13 / scale, a23 = raw_a23 / scale;
  const double b12 = y[0].dot(y[1]), b13 = y[0].dot(y[2]), b23 = y[1].dot(y[2]);

  // Quadratic forms l^T Mij l = Q_ij(l).
  Eigen::Matrix3d m12, m13, m23;
  m12 << 1, -b12, 0, -b12, 1, 0, 0, 0, 0;
  m13 << 1, 0, -b13, 0, 0, 0, -b13, 0, 1;
  m23 << 0, 0, 0, 0, 1, -b23, 0, -b23, 1;
  // Both vanish on the true depths: Q12 / a12 = Q23 / a23 and Q13 / a13 = Q23 / a23.
  const Eigen::Matrix3d form1 = a23 * m12 - a12 * m23;
  const Eigen::Matrix3d form2 = a23 * m13 - a13 * m23;

  // det(form1 + g form2) = c3 g^3 + c2 g^2 + c1 g + c0.
  const double c3 = form2.determinant();
  const double c0 = form1.determinant();
  const double p_plus = (form1 + form2).determinant();
  const double p_minus = (form1 - form2).determinant();
  const double c2 = 0.5 * (p_plus + p_minus) - c0;
  const double c1 = 0.5 * (p_plus - p_minus) - c3;
  double gammas[3];
  int num_gammas = SolveCubicReal(c3, c2, c1, c0, gammas);

  // Pick the degenerate member that is most clearly a pair of real lines (eigenvalues of
  // opposite signs around a zero one).
  double best_quality = -1.0;
  double best_gamma = 0.0;
  Eigen::Matrix3d best_vectors = Eigen::Matrix3d::Identity();
  Eigen::Vector3d best_values = Eigen::Vector3d::Zero();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eigen;
  for (int g = 0; g < num_gammas; ++g) {
    if (!std::isfinite(gammas[g])) continue;
    const Eigen::Matrix3d degenerate = form1 + gammas[g] * form2;
    eigen.compute(degenerate);
    if (eigen.info() != Eigen::Success) continue;
    const Eigen::Vector3d values = eigen.eigenvalues();  // ascending
    // The zero eigenvalue is the one of smallest magnitude; the other two must differ in sign.
    int zero_index = 0;
    for (int k = 1; k < 3; ++k) {
      if (std::abs(values[k]) < std::abs(values[zero_index])) zero_index = k;
    }
    if (zero_index != 1) continue;  // with ascending order, opposite signs put zero in the middle
    if (!(values[0] < 0.0 && values[2] > 0.0)) continue;
    const double quality = std::min(-values[0], values[2]) / std::max(-values[0], values[2]);
    if (quality > best_quality) {
      best_quality = quality;
      best_gamma = gammas[g];
      best_vectors = eigen.eigenvectors();
      best_values = values;
    }
  }
  if (best_quality < 0.0) return 0;

  const Eigen::Vector3d e_negative = best_vectors.col(0);
  const Eigen::Vector3d e_zero = best_vectors.col(1);
  const Eigen::Vector3d e_positive = best_vectors.col(2);
  const double slope = std::sqrt(-best_values[0] / best_values[2]);
  // On the lines form1 = -gamma form2; use whichever has the larger weight.
  const Eigen::Matrix3d& conic = std::abs(best_gamma) < 1.0 ? form2 : form1;

  // Camera-side inverse of the world triangle basis, shared by all solutions.
  Eigen::Matrix3d world_basis;
  world_basis << d12, d13, world_normal;
  const Eigen::Matrix3d world_basis_inverse = world_basis.inverse();

  Eigen::Vector3d found_depths[4];
  int num_found = 0;
  for (int sign = -1; sign <= 1; sign += 2) {
    // Line through the origin spanned by e_zero and v, where v is orthogonal to the line normal.
    const Eigen::Vector3d v = slope * e_positive + sign * e_negative;
    const double g_zz = e_zero.dot(conic * e_zero);
    const double g_zv = e_zero.dot(conic * v);
    const double g_vv = v.dot(conic * v);
    double ratios[2];
    const bool solve_for_zero = std::abs(g_zz) >= std::abs(g_vv);
    const int num_ratios = solve_for_zero ? SolveQuadraticReal(g_zz, 2.0 * g_zv, g_vv, ratios)
                                          : SolveQuadraticReal(g_vv, 2.0 * g_zv, g_zz, ratios);
    for (int r = 0; r < num_ratios; ++r) {
      Eigen::Vector3d direction =
          solve_for_zero ? Eigen::Vector3d(ratios[r] * e_zero + v) : Eigen::Vector3d(e_zero + ratios[r] * v);
      if (!direction.allFinite()) continue;
      if (direction.sum() < 0.0) direction = -direction;
      if (!(direction.minCoeff() > 0.0)) continue;  // all points in front of the camera
      const double q23 = direction[1] * direction[1] + direction[2] * direction[2] -
                         2.0 * b23 * direction[1] * direction[2];
      const double q12 = direction[0] * direction[0] + direction[1] * direction[1] -
                         2.0 * b12 * direction[0] * direction[1];
      const double q13 = direction[0] * direction[0] + direction[2] * direction[2] -
                         2.0 * b13 * direction[0] * direction[2];
      // Scale from the longest side, the best conditioned.
      double k2 = 0.0;
      if (a23 >= a12 && a23 >= a13) k2 = a23 / q23;
      else if (a12 >= a13) k2 = a12 / q12;
      else k2 = a13 / q13;
      if (!(k2 > 0.0) || !std::isfinite(k2)) continue;
      Eigen::Vector3d depths = std::sqrt(k2) * direction;
      RefineDepths(b12, b13, b23, a12, a13, a23, &depths);
      if (!depths.allFinite() || !(depths.minCoeff() > 0.0)) continue;
      bool duplicate = false;
      for (int f = 0; f < num_found; ++f) {
        if ((found_depths[f] - depths).norm() < 1e-9 * depths.norm()) duplicate = true;
      }
      if (duplicate || num_found == 4) continue;
      found_depths[num_found++] = depths;
    }
  }

  const double distance_scale = std::sqrt(scale);
  for (int f = 0; f < num_found; ++f) {
    const Eigen::Vector3d depths = found_depths[f] * distance_scale;
    const Eigen::Vector3d c1 = depths[0] * y[0];
    const Eigen::Vector3d c2 = depths[1] * y[1];
    const Eigen::Vector3d c3 = depths[2] * y[2];
    Eigen::Matrix3d camera_basis;
    camera_basis << c1 - c2, c1 - c3, (c1 - c2).cross(c1 - c3);
    Eigen::Matrix3d rotation = camera_basis * world_basis_inverse;
    // One Newton step of the polar decomposition removes round-off non-orthogonality.
    rotation = 0.5 * (rotation + rotation.inverse().transpose());
    if (!rotation.allFinite() || rotation.determinant() < 0.0) continue;
    CameraPose pose;
    pose.rotation = rotation;
    pose.translation = c1 - rotation * points[0];
    if (!pose.translation.allFinite()) continue;
    poses->push_back(pose);
  }
  return static_cast<int>(poses->size());
}

}  // namespace cpfloc
