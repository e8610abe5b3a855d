#include "index/deterministic_random.h"

#include <cmath>

namespace cpfloc::index_internal {

double PortableLog(double x) {
  // x = m * 2^e with m in [sqrt(1/2), sqrt(2)) (frexp and the doubling are exact);
  // log m = 2 atanh(z), z = (m - 1) / (m + 1) in (-0.172, 0.172): the odd series converges by a
  // factor z^2 < 0.03 per term, and log(1) is exactly 0.
  int e = 0;
  double m = std::frexp(x, &e);
  if (m < 0.70710678118654752440) {
    m *= 2.0;
    --e;
  }
  const double z = (m - 1.0) / (m + 1.0);
  const double z2 = z * z;
  double term = z;
  double sum = 0.0;
  for (int k = 0; k < 40; ++k) {
    const double add = term / (2 * k + 1);
    sum += add;
    if (std::fabs(add) < 1e-18) break;
    term *= z2;
  }
  constexpr double kLn2 = 0.69314718055994530941723212145817656807550013436026;
  return 2.0 * sum + static_cast<double>(e) * kLn2;
}

double PortableGaussian::operator()(std::mt19937_64& rng) {
  if (has_spare_) {
    has_spare_ = false;
    return spare_;
  }
  double u, v, s;
  do {
    u = 2.0 * UniformUnit(rng) - 1.0;
    v = 2.0 * UniformUnit(rng) - 1.0;
    s = u * u + v * v;
  } while (s >= 1.0 || s == 0.0);
  const double factor = std::sqrt(-2.0 * PortableLog(s) / s);
  spare_ = v * factor;
  has_spare_ = true;
  return u * factor;
}

}  // namespace cpfloc::index_internal
