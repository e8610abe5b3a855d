#include "geometry/solvers/p4pf.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <string>

#include <Eigen/Dense>

namespace cpfloc {
namespace {

// Monomials in (a1, a2, a3) of total degree <= 4, ordered by degree: 1, 3, 6, 10, 15 of them.
struct MonomialTable {
  static constexpr int kCount = 35;
  std::array<std::array<int, 3>, kCount> exponents{};
  int index[5][5][5];

  MonomialTable() {
    for (auto& plane : index)
      for (auto& row : plane)
        for (int& value : row) value = -1;
    int n = 0;
    for (int degree = 0; degree <= 4; ++degree) {
      for (int i = degree; i >= 0; --i) {
        for (int j = degree - i; j >= 0; --j) {
          const int k = degree - i - j;
          exponents[n] = {i, j, k};
          index[i][j][k] = n++;
        }
      }
    }
  }
  int Of(int i, int j, int k) const { return index[i][j][k]; }
};

const MonomialTable& Monomials() {
  static const MonomialTable table;
  return table;
}

constexpr int kNumQuadratic = 10;  // monomials of degree <= 2
constexpr int kNumCubic = 20;      // monomials of degree <= 3
constexpr int kNumSolutions = 8;
// Smallest / largest singular value of the centred 3D points below which the sample is treated
// as planar.
constexpr double kPlanarityThreshold = 1e-6;

using Matrix12x4 = Eigen::Matrix<double, 12, 4>;

// Quadratic form a^T G a, a = (a1, a2, a3, 1), for m_i . m_j with M(a) = sum a_k M_k.
Eigen::Matrix4d RowDotForm(const Matrix12x4& basis, int row_i, int row_j) {
  Eigen::Matrix4d form;
  for (int k = 0; k < 4; ++k) {
    for (int l = 0; l < 4; ++l) {
      form(k, l) = basis.col(k).segment<3>(4 * row_i).dot(basis.col(l).segment<3>(4 * row_j));
    }
  }
  return 0.5 * (form + form.transpose());
}

// Coefficients on the 10 monomials of degree <= 2 of a^T G a (symmetric G).
std::array<double, kNumQuadratic> QuadricCoefficients(const Eigen::Matrix4d& form) {
  const MonomialTable& table = Monomials();
  std::array<double, kNumQuadratic> coefficients{};
  for (int k = 0; k < 4; ++k) {
    for (int l = k; l < 4; ++l) {
      int e[3] = {0, 0, 0};
      if (k < 3) ++e[k];
      if (l < 3) ++e[l];
      coefficients[table.Of(e[0], e[1], e[2])] += (k == l ? 1.0 : 2.0) * form(k, l);
    }
  }
  return coefficients;
}

double EvaluateForm(const Eigen::Matrix4d& form, const Eigen::Vector3d& a) {
  const Eigen::Vector4d h(a[0], a[1], a[2], 1.0);
  return h.dot(form * h);
}

Eigen::Vector3d FormGradient(const Eigen::Matrix4d& form, const Eigen::Vector3d& a) {
  const Eigen::Vector4d h(a[0], a[1], a[2], 1.0);
  return 2.0 * (form * h).head<3>();
}


// Square-pixel, centred-principal-point camera from a plane-induced homography H ~ K [r1 r2 t],
// K = diag(f, f, 1), for points q_i on the plane z = 0 of a frame `plane_from_world`.
// Appends at most one solution (normalised frame: caller un-normalises).
bool SolvePlanar(const Eigen::Vector2d x[4], const Eigen::Vector2d q[4], const P4PfOptions& options,
                 Eigen::Matrix3d* rotation_plane, Eigen::Vector3d* translation, double* focal) {
  Eigen::Matrix<double, 9, 8> system_transposed = Eigen::Matrix<double, 9, 8>::Zero();
  for (int i = 0; i < 4; ++i) {
    const Eigen::Vector3d h(q[i].x(), q[i].y(), 1.0);
    // x_i x (H q_i) = 0: h1.q - u h3.q = 0, h2.q - v h3.q = 0 (H row-major).
    system_transposed.col(2 * i).segment<3>(0) = h;
    system_transposed.col(2 * i).segment<3>(6) = -x[i].x() * h;
    system_transposed.col(2 * i + 1).segment<3>(3) = h;
    system_transposed.col(2 * i + 1).segment<3>(6) = -x[i].y() * h;
  }
  const Eigen::ColPivHouseholderQR<Eigen::Matrix<double, 9, 8>> qr(system_transposed);
  if (!(std::abs(qr.matrixR()(7, 7)) > 1e-9 * std::abs(qr.matrixR()(0, 0)))) return false;
  const Eigen::Matrix<double, 9, 9> full_q = qr.householderQ();
  const Eigen::Matrix<double, 9, 1> h = full_q.col(8);
  Eigen::Matrix3d homography;
  homography << h.segment<3>(0).transpose(), h.segment<3>(3).transpose(), h.segment<3>(6).transpose();
  const Eigen::Vector3d h1 = homography.col(0), h2 = homography.col(1);
  // K^-1 h1 . K^-1 h2 = 0 and |K^-1 h1| = |K^-1 h2|, linear in (1/fx^2, 1/fy^2).
  Eigen::Matrix2d a;
  a << h1.x() * h2.x(), h1.y() * h2.y(), h1.x() * h1.x() - h2.x() * h2.x(),
      h1.y() * h1.y() - h2.y() * h2.y();
  const Eigen::Vector2d b(-h1.z() * h2.z(), -(h1.z() * h1.z() - h2.z() * h2.z()));
  const double det = a.determinant();
  if (!(std::abs(det) > 1e-14 * a.squaredNorm())) return false;
  const Eigen::Vector2d inverse_squared_focals = a.inverse() * b;
  if (!(inverse_squared_focals.minCoeff() > 0.0)) return false;
  const double fx = 1.0 / std::sqrt(inverse_squared_focals.x());
  const double fy = 1.0 / std::sqrt(inverse_squared_focals.y());
  if (std::abs(fx / fy - 1.0) > options.max_aspect_deviation) return false;
  const double f = std::sqrt(fx * fy);
  Eigen::Matrix3d calibrated = homography;
  calibrated.row(0) /= f;
  calibrated.row(1) /= f;
  const double n1 = calibrated.col(0).norm(), n2 = calibrated.col(1).norm();
  if (!(n1 > 0.0) || !(n2 > 0.0)) return false;
  const double scale = 0.5 * (n1 + n2);
  Eigen::Vector3d r1 = calibrated.col(0) / n1, r2 = calibrated.col(1) / n2;
  Eigen::Vector3d t = calibrated.col(2) / scale;
  // The plane origin (centroid of the points) must be in front of the camera.
  if (t.z() < 0.0) {
    r1 = -r1;
    r2 = -r2;
    t = -t;
  }
  Eigen::Matrix3d r;
  r << r1, r2, r1.cross(r2);
  r = 0.5 * (r + r.inverse().transpose());
  if (!r.allFinite() || !t.allFinite()) return false;
  *rotation_plane = r;
  *translation = t;
  *focal = f;
  return true;
}

// The three orthogonality quadrics f_k(a) = h^T G_k h, h = (a1, a2, a3, 1), share up to 8
// solutions. Two ways to find them; each writes its (real) solutions to `solutions` and returns
// their count, before the Newton polish both share.

// Degree-4 Macaulay matrix (30 x 35): its kernel holds the solutions' monomial vectors, and the
// multiplication by a linear form on it is an 8 x 8 eigenproblem.
int SolveQuadricsMacaulay(const Eigen::Matrix4d* const forms[3], Eigen::Vector3d solutions[8]) {
  const MonomialTable& table = Monomials();
  Eigen::Matrix<double, MonomialTable::kCount, 30> macaulay_transposed =
      Eigen::Matrix<double, MonomialTable::kCount, 30>::Zero();
  for (int q = 0; q < 3; ++q) {
    const std::array<double, kNumQuadratic> coefficients = QuadricCoefficients(*forms[q]);
    for (int m = 0; m < kNumQuadratic; ++m) {
      const auto& em = table.exponents[m];
      for (int t = 0; t < kNumQuadratic; ++t) {
        const auto& et = table.exponents[t];
        macaulay_transposed(table.Of(em[0] + et[0], em[1] + et[1], em[2] + et[2]),
                            q * kNumQuadratic + m) = coefficients[t];
      }
    }
  }
  const Eigen::ColPivHouseholderQR<Eigen::Matrix<double, MonomialTable::kCount, 30>> macaulay_qr(
      macaulay_transposed);
  const auto& macaulay_r = macaulay_qr.matrixR();
  // Three syzygies (f_i f_j = f_j f_i) make the rank 27; less means a degenerate system.
  if (!(std::abs(macaulay_r(26, 26)) > 1e-11 * std::abs(macaulay_r(0, 0)))) return 0;
  // Last 8 columns of Q: apply the reflectors to [0; I] instead of forming Q.
  Eigen::Matrix<double, MonomialTable::kCount, kNumSolutions> kernel =
      Eigen::Matrix<double, MonomialTable::kCount, kNumSolutions>::Zero();
  kernel.bottomRows<kNumSolutions>().setIdentity();
  kernel.applyOnTheLeft(macaulay_qr.householderQ());

  // kernel = V T^-1 with V the monomial vectors of the solutions. Multiplication by
  // l = c . a maps the degree <= 3 rows to degree <= 4 rows: V_{lS} = V_S diag(l(solutions)).
  const double shift[3] = {0.5773502691896258, 0.4082482904638630, 0.7071067811865476};
  Eigen::Matrix<double, kNumCubic, kNumSolutions> kernel_low;
  Eigen::Matrix<double, kNumCubic, kNumSolutions> kernel_shifted =
      Eigen::Matrix<double, kNumCubic, kNumSolutions>::Zero();
  for (int s = 0; s < kNumCubic; ++s) {
    const auto& e = table.exponents[s];
    kernel_low.row(s) = kernel.row(s);
    kernel_shifted.row(s) += shift[0] * kernel.row(table.Of(e[0] + 1, e[1], e[2]));
    kernel_shifted.row(s) += shift[1] * kernel.row(table.Of(e[0], e[1] + 1, e[2]));
    kernel_shifted.row(s) += shift[2] * kernel.row(table.Of(e[0], e[1], e[2] + 1));
  }
  const Eigen::HouseholderQR<Eigen::Matrix<double, kNumCubic, kNumSolutions>> low_qr(kernel_low);
  const Eigen::Matrix<double, kNumSolutions, kNumSolutions> action = low_qr.solve(kernel_shifted);
  if (!action.allFinite()) return 0;
  const Eigen::EigenSolver<Eigen::Matrix<double, kNumSolutions, kNumSolutions>> eigen(action);
  if (eigen.info() != Eigen::Success) return 0;

  const int index_a1 = table.Of(1, 0, 0), index_a2 = table.Of(0, 1, 0), index_a3 = table.Of(0, 0, 1);
  int count = 0;
  for (int sol = 0; sol < kNumSolutions; ++sol) {
    const std::complex<double> lambda = eigen.eigenvalues()[sol];
    if (std::abs(lambda.imag()) > 1e-6 * std::max(1.0, std::abs(lambda.real()))) continue;
    const Eigen::Matrix<double, kNumSolutions, 1> t = eigen.eigenvectors().col(sol).real();
    const Eigen::Matrix<double, kNumCubic, 1> monomials = kernel_low * t;
    const double constant = monomials[0];
    if (!(std::abs(constant) > 1e-12 * monomials.norm())) continue;  // solution at infinity
    solutions[count++] = Eigen::Vector3d(monomials[index_a1] / constant,
                                         monomials[index_a2] / constant,
                                         monomials[index_a3] / constant);
  }
  return count;
}

// Polynomials in one variable, lowest degree first, degree <= 8.
using Poly = std::array<double, 9>;

Poly PolyMul(const Poly& a, int degree_a, const Poly& b, int degree_b) {
  Poly out{};
  for (int i = 0; i <= degree_a; ++i) {
    for (int j = 0; j <= degree_b; ++j) out[i + j] += a[i] * b[j];
  }
  return out;
}

Poly operator+(const Poly& a, const Poly& b) {
  Poly out;
  for (int i = 0; i < 9; ++i) out[i] = a[i] + b[i];
  return out;
}

Poly operator-(const Poly& a, const Poly& b) {
  Poly out;
  for (int i = 0; i < 9; ++i) out[i] = a[i] - b[i];
  return out;
}

double PolyValue(const Poly& p, int degree, double x) {
  double v = p[degree];
  for (int i = degree - 1; i >= 0; --i) v = v * x + p[i];
  return v;
}

// Hidden-variable resultant (the idea of Kukelova et al., "Efficient intersection of three
// quadrics", CVPR 2016; our own derivation). With v one unknown and p, q the other two, the
// three quadrics are linear in their p^2, q^2, pq terms, whose coefficients do not involve v:
// solving that 3 x 3 system gives
//   p^2 = a0 + b0 p + c0 q,  q^2 = a1 + b1 p + c1 q,  pq = a2 + b2 p + c2 q,
// with a_r quadratic and b_r, c_r linear in v. The identities p (pq) = q (p^2), q (pq) = p (q^2)
// and (p^2)(q^2) = (pq)^2, reduced by the same three relations, are three equations linear in
// (1, p, q): M(v) (1, p, q)^T = 0 with polynomial entries of degrees (3, 2, 2), (3, 2, 2),
// (4, 3, 3), so det M(v) has degree 8, vanishing at the v of the 8 solutions; each real root
// gives (1, p, q) as M(v)'s null vector. Unknown v is the one whose 3 x 3 system is best
// conditioned.
int SolveQuadricsHiddenVariable(const Eigen::Matrix4d* const forms[3], Eigen::Vector3d solutions[8]) {
  // Per hidden variable v: (v, p, q); the system's conditioning by Hadamard's ratio.
  constexpr int kOrder[3][3] = {{0, 1, 2}, {1, 0, 2}, {2, 0, 1}};
  double best_ratio = -1.0;
  int best = 0;
  Eigen::Matrix3d best_system;
  for (int choice = 0; choice < 3; ++choice) {
    const int p = kOrder[choice][1], q = kOrder[choice][2];
    Eigen::Matrix3d system;
    for (int k = 0; k < 3; ++k) {
      const Eigen::Matrix4d& g = *forms[k];
      system.row(k) << g(p, p), g(q, q), 2.0 * g(p, q);
    }
    const double norms = system.col(0).norm() * system.col(1).norm() * system.col(2).norm();
    const double ratio = norms > 0.0 ? std::abs(system.determinant()) / norms : 0.0;
    if (ratio > best_ratio) {
      best_ratio = ratio;
      best = choice;
      best_system = system;
    }
  }
  if (!(best_ratio > 1e-12)) return 0;
  const int v = kOrder[best][0], p = kOrder[best][1], q = kOrder[best][2];
  // The rest of each quadric, on (v^2, vp, vq, v, p, q, 1).
  Eigen::Matrix<double, 3, 7> rest;
  for (int k = 0; k < 3; ++k) {
    const Eigen::Matrix4d& g = *forms[k];
    rest.row(k) << g(v, v), 2.0 * g(v, p), 2.0 * g(v, q), 2.0 * g(v, 3), 2.0 * g(p, 3),
        2.0 * g(q, 3), g(3, 3);
  }
  const Eigen::Matrix<double, 3, 7> reduced = -best_system.inverse() * rest;
  if (!reduced.allFinite()) return 0;
  Poly a[3], b[3], c[3];
  for (int r = 0; r < 3; ++r) {
    a[r] = Poly{reduced(r, 6), reduced(r, 3), reduced(r, 0)};
    b[r] = Poly{reduced(r, 4), reduced(r, 1)};
    c[r] = Poly{reduced(r, 5), reduced(r, 2)};
  }
  const auto mul = [](const Poly& x, int dx, const Poly& y, int dy) { return PolyMul(x, dx, y, dy); };
  // p (pq) - q (p^2) = 0 and q (pq) - p (q^2) = 0.
  const Poly m10 = mul(b[2], 1, a[0], 2) + mul(c[2], 1, a[2], 2) - mul(b[0], 1, a[2], 2) - mul(c[0], 1, a[1], 2);
  const Poly m11 = a[2] + mul(c[2], 1, b[2], 1) - mul(c[0], 1, b[1], 1);
  const Poly m12 = mul(b[2], 1, c[0], 1) + mul(c[2], 1, c[2], 1) - a[0] - mul(b[0], 1, c[2], 1) - mul(c[0], 1, c[1], 1);
  const Poly m20 = mul(b[2], 1, a[2], 2) + mul(c[2], 1, a[1], 2) - mul(b[1], 1, a[0], 2) - mul(c[1], 1, a[2], 2);
  const Poly m21 = mul(b[2], 1, b[2], 1) + mul(c[2], 1, b[1], 1) - a[1] - mul(b[1], 1, b[0], 1) - mul(c[1], 1, b[2], 1);
  const Poly m22 = a[2] + mul(b[2], 1, c[2], 1) - mul(b[1], 1, c[0], 1);
  // (p^2)(q^2) - (pq)^2 = 0, its p^2, pq, q^2 terms reduced.
  const Poly e = mul(b[0], 1, b[1], 1) - mul(b[2], 1, b[2], 1);
  const Poly g = mul(b[0], 1, c[1], 1) + mul(c[0], 1, b[1], 1) - mul(b[2], 1, c[2], 1) - mul(b[2], 1, c[2], 1);
  const Poly h = mul(c[0], 1, c[1], 1) - mul(c[2], 1, c[2], 1);
  const Poly m30 = mul(a[0], 2, a[1], 2) - mul(a[2], 2, a[2], 2) + mul(e, 2, a[0], 2) + mul(g, 2, a[2], 2) + mul(h, 2, a[1], 2);
  const Poly m31 = mul(a[0], 2, b[1], 1) + mul(a[1], 2, b[0], 1) - mul(a[2], 2, b[2], 1) - mul(a[2], 2, b[2], 1) +
                   mul(e, 2, b[0], 1) + mul(g, 2, b[2], 1) + mul(h, 2, b[1], 1);
  const Poly m32 = mul(a[0], 2, c[1], 1) + mul(a[1], 2, c[0], 1) - mul(a[2], 2, c[2], 1) - mul(a[2], 2, c[2], 1) +
                   mul(e, 2, c[0], 1) + mul(g, 2, c[2], 1) + mul(h, 2, c[1], 1);
  // det M(v) by the first row.
  const Poly minor0 = mul(m21, 2, m32, 3) - mul(m22, 2, m31, 3);
  const Poly minor1 = mul(m20, 3, m32, 3) - mul(m22, 2, m30, 4);
  const Poly minor2 = mul(m20, 3, m31, 3) - mul(m21, 2, m30, 4);
  const Poly det = mul(m10, 3, minor0, 5) - mul(m11, 2, minor1, 6) + mul(m12, 2, minor2, 6);

  // Real roots from the companion matrix of the polynomial scaled to v = s w (balanced
  // coefficients), with the leading coefficients that vanish dropped.
  double max_coefficient = 0.0;
  for (double x : det) max_coefficient = std::max(max_coefficient, std::abs(x));
  if (!(max_coefficient > 0.0) || !std::isfinite(max_coefficient)) return 0;
  int degree = 8;
  while (degree > 0 && std::abs(det[degree]) <= 1e-14 * max_coefficient) --degree;
  if (degree == 0) return 0;
  int lowest = 0;  // v = 0 roots of multiplicity `lowest`
  while (lowest < degree && std::abs(det[lowest]) <= 1e-14 * max_coefficient) ++lowest;
  const double scale =
      lowest < degree ? std::pow(std::abs(det[lowest] / det[degree]), 1.0 / (degree - lowest)) : 1.0;
  Poly scaled{};
  for (int i = 0; i <= degree; ++i) scaled[i] = det[i] * std::pow(scale, i) / (det[degree] * std::pow(scale, degree));
  double roots[8];
  int num_roots = 0;
  for (int i = 0; i < lowest; ++i) roots[num_roots++] = 0.0;
  const int reduced_degree = degree - lowest;
  if (reduced_degree > 0) {
    Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, 8, 8> companion =
        Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, 8, 8>::Zero(reduced_degree, reduced_degree);
    for (int i = 1; i < reduced_degree; ++i) companion(i, i - 1) = 1.0;
    for (int i = 0; i < reduced_degree; ++i) companion(i, reduced_degree - 1) = -scaled[lowest + i];
    const Eigen::EigenSolver<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, 8, 8>> eigen(
        companion, /*computeEigenvectors=*/false);
    if (eigen.info() != Eigen::Success) return 0;
    for (int i = 0; i < reduced_degree; ++i) {
      const std::complex<double> w = eigen.eigenvalues()[i];
      if (std::abs(w.imag()) > 1e-6 * std::max(1.0, std::abs(w.real()))) continue;
      roots[num_roots++] = w.real() * scale;
    }
  }

  int count = 0;
  for (int r = 0; r < num_roots; ++r) {
    const double x = roots[r];
    const int degrees[3][3] = {{3, 2, 2}, {3, 2, 2}, {4, 3, 3}};
    const Poly* entries[3][3] = {{&m10, &m11, &m12}, {&m20, &m21, &m22}, {&m30, &m31, &m32}};
    Eigen::Matrix3d m;
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) m(i, j) = PolyValue(*entries[i][j], degrees[i][j], x);
    }
    // (1, p, q) spans M's null space: the cross product of the two rows that are most
    // independent.
    Eigen::Vector3d null = m.row(0).cross(m.row(1));
    for (const auto& [i, j] : {std::pair{0, 2}, std::pair{1, 2}}) {
      const Eigen::Vector3d candidate = m.row(i).cross(m.row(j));
      if (candidate.squaredNorm() > null.squaredNorm()) null = candidate;
    }
    if (!(std::abs(null[0]) > 1e-12 * null.norm())) continue;  // at infinity
    Eigen::Vector3d solution;
    solution[v] = x;
    solution[p] = null[1] / null[0];
    solution[q] = null[2] / null[0];
    if (solution.allFinite()) solutions[count++] = solution;
  }
  return count;
}

}  // namespace

Status P4PfOptions::Validate() const {
  if (!(min_focal > 0.0) || !std::isfinite(min_focal)) {
    return InvalidArgumentError("P4PfOptions.min_focal = " + std::to_string(min_focal) +
                                " must be finite and > 0");
  }
  if (!(max_focal >= min_focal) || !std::isfinite(max_focal)) {
    return InvalidArgumentError("P4PfOptions.max_focal = " + std::to_string(max_focal) +
                                " must be finite and >= min_focal = " + std::to_string(min_focal));
  }
  if (!(max_aspect_deviation >= 0.0) || !(max_aspect_deviation < 1.0)) {
    return InvalidArgumentError("P4PfOptions.max_aspect_deviation = " +
                                std::to_string(max_aspect_deviation) + " must be in [0, 1)");
  }
  return Status::Ok();
}

int SolveP4Pf(const Eigen::Vector2d points2d[4], const Eigen::Vector3d points3d[4],
              const P4PfOptions& options, std::vector<CameraPose>* poses,
              std::vector<double>* focals) {
  poses->clear();
  focals->clear();
  for (int i = 0; i < 4; ++i) {
    if (!points2d[i].allFinite() || !points3d[i].allFinite()) return 0;
  }

  // Normalise: 3D points centred with unit RMS radius; 2D points scaled (never shifted: the
  // principal point must stay at the origin) to unit RMS radius.
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (int i = 0; i < 4; ++i) centroid += points3d[i];
  centroid /= 4.0;
  double scale3d = 0.0, scale2d = 0.0;
  for (int i = 0; i < 4; ++i) {
    scale3d += (points3d[i] - centroid).squaredNorm();
    scale2d += points2d[i].squaredNorm();
  }
  scale3d = std::sqrt(scale3d / 4.0);
  scale2d = std::sqrt(scale2d / 4.0);
  if (!(scale3d > 0.0) || !(scale2d > 0.0)) return 0;
  Eigen::Vector3d X[4];
  Eigen::Vector2d x[4];
  for (int i = 0; i < 4; ++i) {
    X[i] = (points3d[i] - centroid) / scale3d;
    x[i] = points2d[i] / scale2d;
  }

  // Image-side degeneracy: coincident or collinear image points.
  Eigen::Vector2d mean2d = Eigen::Vector2d::Zero();
  for (int i = 0; i < 4; ++i) mean2d += x[i];
  mean2d /= 4.0;
  Eigen::Matrix2d scatter = Eigen::Matrix2d::Zero();
  for (int i = 0; i < 4; ++i) {
    scatter += (x[i] - mean2d) * (x[i] - mean2d).transpose();
    for (int j = i + 1; j < 4; ++j) {
      if ((x[i] - x[j]).squaredNorm() < 1e-16) return 0;
    }
  }
  const double scatter_trace = scatter.trace();
  if (!(scatter.determinant() > 1e-10 * scatter_trace * scatter_trace)) return 0;

  // Coplanar points (and near-coplanar ones, where the orthogonality quadrics acquire nearly
  // double roots from rank-1 P's and the eigenproblem loses accuracy) go through the homography.
  const auto finish = [&](const Eigen::Matrix3d& rotation, const Eigen::Vector3d& translation,
                          double focal_normalized) {
    for (int i = 0; i < 4; ++i) {
      if (!(rotation.row(2).dot(X[i]) + translation.z() > 0.0)) return;
    }
    const double focal = focal_normalized * scale2d;
    if (!std::isfinite(focal) || focal < options.min_focal || focal > options.max_focal) return;
    CameraPose pose;
    pose.rotation = rotation;
    pose.translation = scale3d * translation - rotation * centroid;
    if (!pose.translation.allFinite()) return;
    poses->push_back(pose);
    focals->push_back(focal);
  };
  Eigen::Matrix<double, 3, 4> centred;
  for (int i = 0; i < 4; ++i) centred.col(i) = X[i];
  const Eigen::JacobiSVD<Eigen::Matrix<double, 3, 4>> svd(centred, Eigen::ComputeFullU);
  const Eigen::Vector3d singular = svd.singularValues();
  if (!(singular[1] > 1e-6 * singular[0])) return 0;  // collinear 3D points
  if (singular[2] < kPlanarityThreshold * singular[0]) {
    Eigen::Matrix3d plane_from_world = svd.matrixU().transpose();
    if (plane_from_world.determinant() < 0.0) plane_from_world.row(2) *= -1.0;
    Eigen::Vector2d q[4];
    for (int i = 0; i < 4; ++i) q[i] = (plane_from_world * X[i]).head<2>();
    Eigen::Matrix3d cam_from_plane;
    Eigen::Vector3d translation;
    double focal_normalized = 0.0;
    if (SolvePlanar(x, q, options, &cam_from_plane, &translation, &focal_normalized)) {
      finish(cam_from_plane * plane_from_world, translation, focal_normalized);
    }
    return static_cast<int>(poses->size());
  }

  // x_i x (P X_i) = 0: rows p1.Xh - u p3.Xh = 0 and p2.Xh - v p3.Xh = 0.
  Eigen::Matrix<double, 12, 8> system_transposed = Eigen::Matrix<double, 12, 8>::Zero();
  for (int i = 0; i < 4; ++i) {
    const Eigen::Vector4d h(X[i].x(), X[i].y(), X[i].z(), 1.0);
    system_transposed.col(2 * i).segment<4>(0) = h;
    system_transposed.col(2 * i).segment<4>(8) = -x[i].x() * h;
    system_transposed.col(2 * i + 1).segment<4>(4) = h;
    system_transposed.col(2 * i + 1).segment<4>(8) = -x[i].y() * h;
  }
  const Eigen::ColPivHouseholderQR<Eigen::Matrix<double, 12, 8>> linear_qr(system_transposed);
  const auto& linear_r = linear_qr.matrixR();
  if (!(std::abs(linear_r(7, 7)) > 1e-9 * std::abs(linear_r(0, 0)))) return 0;
  const Eigen::Matrix<double, 12, 12> linear_q = linear_qr.householderQ();
  const Matrix12x4 basis = linear_q.rightCols<4>();

  // Constraints on M's rows: the three orthogonality quadrics and the square-pixel one.
  const Eigen::Matrix4d form12 = RowDotForm(basis, 0, 1);
  const Eigen::Matrix4d form13 = RowDotForm(basis, 0, 2);
  const Eigen::Matrix4d form23 = RowDotForm(basis, 1, 2);
  const Eigen::Matrix4d* forms[3] = {&form12, &form13, &form23};

  Eigen::Vector3d candidates[kNumSolutions];
  const int num_candidates = options.method == P4PfMethod::kMacaulay
                                 ? SolveQuadricsMacaulay(forms, candidates)
                                 : SolveQuadricsHiddenVariable(forms, candidates);
  for (int sol = 0; sol < num_candidates; ++sol) {
    Eigen::Vector3d a = candidates[sol];
    // Newton on the three orthogonality quadrics.
    for (int iteration = 0; iteration < 3; ++iteration) {
      const Eigen::Vector3d residual(EvaluateForm(form12, a), EvaluateForm(form13, a),
                                     EvaluateForm(form23, a));
      Eigen::Matrix3d jacobian;
      jacobian.row(0) = FormGradient(form12, a).transpose();
      jacobian.row(1) = FormGradient(form13, a).transpose();
      jacobian.row(2) = FormGradient(form23, a).transpose();
      const Eigen::FullPivLU<Eigen::Matrix3d> lu(jacobian);
      if (!lu.isInvertible()) break;
      const Eigen::Vector3d step = lu.solve(residual);
      if (!step.allFinite()) break;
      a -= step;
      if (step.norm() < 1e-15 * (1.0 + a.norm())) break;
    }
    if (!a.allFinite()) continue;

    const Eigen::Matrix<double, 12, 1> p = basis * Eigen::Vector4d(a[0], a[1], a[2], 1.0);
    Eigen::Matrix3d m;
    m << p.segment<3>(0).transpose(), p.segment<3>(4).transpose(), p.segment<3>(8).transpose();
    const double n1 = m.row(0).norm(), n2 = m.row(1).norm(), n3 = m.row(2).norm();
    if (!(n1 > 0.0) || !(n2 > 0.0) || !(n3 > 0.0)) continue;
    if (std::abs(n1 / n2 - 1.0) > options.max_aspect_deviation) continue;
    Eigen::Matrix3d rotation;
    rotation << m.row(0) / n1, m.row(1) / n2, m.row(2) / n3;
    Eigen::Vector3d translation(p[3] / n1, p[7] / n2, p[11] / n3);
    if (rotation.determinant() < 0.0) {
      rotation = -rotation;
      translation = -translation;
    }
    rotation = 0.5 * (rotation + rotation.inverse().transpose());
    if (!rotation.allFinite()) continue;
    finish(rotation, translation, std::sqrt(n1 * n2) / n3);
  }
  return static_cast<int>(poses->size());
}

}  // namespace cpfloc
