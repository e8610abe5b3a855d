// Random numbers that are identical on every platform for a given seed: std::mt19937_64 is fully
// specified by the standard, but its distributions (uniform_real, normal) are not, so the
// conversions here are our own and use only exactly rounded operations (+ - * / sqrt).
#pragma once

#include <cstdint>
#include <random>

namespace cpfloc::index_internal {

// Uniform in [0, 1) with 53 random bits.
inline double UniformUnit(std::mt19937_64& rng) {
  return static_cast<double>(rng() >> 11) * 0x1.0p-53;
}

// Uniform integer in [0, n), n >= 1 (rejection sampling: unbiased).
inline uint64_t UniformIndex(std::mt19937_64& rng, uint64_t n) {
  const uint64_t limit = UINT64_MAX - UINT64_MAX % n;
  uint64_t r;
  do {
    r = rng();
  } while (r >= limit);
  return r % n;
}

// Natural logarithm from basic operations only, accurate to a few ulps for finite x > 0.
double PortableLog(double x);

// Standard normal samples (Marsaglia's polar method); keeps the second sample of each pair.
class PortableGaussian {
 public:
  double operator()(std::mt19937_64& rng);

 private:
  bool has_spare_ = false;
  double spare_ = 0.0;
};

// Mixes a seed with a stream index (SplitMix64 finaliser) so that derived streams are unrelated.
inline uint64_t DeriveSeed(uint64_t seed, uint64_t stream) {
  uint64_t z = seed + 0x9E3779B97F4A7C15ull * (stream + 1);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

}  // namespace cpfloc::index_internal
