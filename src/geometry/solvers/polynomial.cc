#include "geometry/solvers/polynomial.h"

#include <algorithm>
#include <cmath>

namespace cpfloc {

int SolveQuadraticReal(double c2, double c1, double c0, double roots[2]) {
  const double scale = std::max({std::abs(c2), std::abs(c1), std::abs(c0)});
  if (!(scale > 0.0) || !std::isfinite(scale)) return 0;
  c2 /= scale;
  c1 /= scale;
  c0 /= scale;
  if (std::abs(c2) < 1e-14) {
    if (std::abs(c1) < 1e-14) return 0;
    roots[0] = -c0 / c1;
    return 1;
  }
  const double discriminant = c1 * c1 - 4.0 * c2 * c0;
  if (discriminant < 0.0) return 0;
  // Numerically stable form: avoid cancellation between -c1 and the square root.
  const double q = -0.5 * (c1 + std::copysign(std::sqrt(discriminant), c1));
  roots[0] = q / c2;
  if (q == 0.0) {
    roots[1] = 0.0;
    return 2;
  }
  roots[1] = c0 / q;
  return 2;
}

int SolveCubicReal(double c3, double c2, double c1, double c0, double roots[3]) {
  const double scale = std::max({std::abs(c3), std::abs(c2), std::abs(c1), std::abs(c0)});
  if (!(scale > 0.0) || !std::isfinite(scale)) return 0;
  if (std::abs(c3) < 1e-12 * scale) return SolveQuadraticReal(c2, c1, c0, roots);
  const double a = c2 / c3, b = c1 / c3, c = c0 / c3;
  // Depressed cubic t^3 + p t + q with x = t - a/3.
  const double a3 = a / 3.0;
  const double p = b - a * a3;
  const double q = 2.0 * a3 * a3 * a3 - a3 * b + c;
  const double half_q = 0.5 * q;
  const double third_p = p / 3.0;
  const double discriminant = half_q * half_q + third_p * third_p * third_p;
  int count = 0;
  if (discriminant > 0.0) {
    const double sqrt_d = std::sqrt(discriminant);
    const double u = std::cbrt(-half_q + (half_q > 0.0 ? -sqrt_d : sqrt_d));
    const double t = (u != 0.0) ? u - third_p / u : 0.0;
    roots[count++] = t - a3;
  } else {
    // Three real roots: trigonometric form.
    const double r = std::sqrt(std::max(0.0, -third_p));
    if (r == 0.0) {
      roots[count++] = -a3;
    } else {
      const double cos_arg = std::clamp(-half_q / (r * r * r), -1.0, 1.0);
      const double phi = std::acos(cos_arg) / 3.0;
      constexpr double kTwoPiOverThree = 2.0943951023931954923;
      for (int k = 0; k < 3; ++k) roots[count++] = 2.0 * r * std::cos(phi - k * kTwoPiOverThree) - a3;
    }
  }
  for (int i = 0; i < count; ++i) {
    double x = roots[i];
    for (int iteration = 0; iteration < 3; ++iteration) {
      const double f = ((x + a) * x + b) * x + c;
      const double df = (3.0 * x + 2.0 * a) * x + b;
      if (df == 0.0) break;
      const double step = f / df;
      if (!std::isfinite(step)) break;
      x -= step;
    }
    roots[i] = x;
  }
  return count;
}

}  // namespace cpfloc
