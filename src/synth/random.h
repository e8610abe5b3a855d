// Small, portable pseudo-random generator for `cpfloc synth`. The standard library's
// distributions are implementation-defined, so a scene generated from a seed would differ between
// standard libraries; this one gives the same numbers everywhere. Every unit of work (a point, an
// image, a query) gets its own stream derived from (seed, tag, index), which keeps generation
// deterministic whatever the number of threads.
#pragma once

#include <cmath>
#include <cstdint>

namespace cpfloc::synth {

// SplitMix64 finaliser: a strong 64-bit mixing function.
inline uint64_t MixBits(uint64_t x) {
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}

// Seed of the stream `index` of kind `tag` (tags keep e.g. point 7 and image 7 independent).
inline uint64_t StreamSeed(uint64_t seed, uint64_t tag, uint64_t index) {
  return MixBits(MixBits(MixBits(seed) ^ tag) ^ index);
}

// xoshiro256** (Blackman and Vigna), seeded through SplitMix64.
class Rng {
 public:
  explicit Rng(uint64_t seed) {
    for (uint64_t& s : state_) {
      seed += 0x9e3779b97f4a7c15ULL;
      s = MixBits(seed);
    }
  }

  uint64_t NextU64() {
    const uint64_t result = RotateLeft(state_[1] * 5, 7) * 9;
    const uint64_t t = state_[1] << 17;
    state_[2] ^= state_[0];
    state_[3] ^= state_[1];
    state_[1] ^= state_[2];
    state_[0] ^= state_[3];
    state_[2] ^= t;
    state_[3] = RotateLeft(state_[3], 45);
    return result;
  }

  // Uniform in [0, 1).
  double Uniform() { return static_cast<double>(NextU64() >> 11) * 0x1.0p-53; }
  double Uniform(double lo, double hi) { return lo + (hi - lo) * Uniform(); }
  // Uniform in [0, n); n > 0 (53-bit resolution: exact enough for any count we draw from).
  uint64_t UniformIndex(uint64_t n) {
    const uint64_t index = static_cast<uint64_t>(Uniform() * static_cast<double>(n));
    return index < n ? index : n - 1;
  }

  // Standard normal (Marsaglia's polar method).
  double Normal() {
    if (has_spare_) {
      has_spare_ = false;
      return spare_;
    }
    double u, v, s;
    do {
      u = 2.0 * Uniform() - 1.0;
      v = 2.0 * Uniform() - 1.0;
      s = u * u + v * v;
    } while (s >= 1.0 || s == 0.0);
    const double factor = std::sqrt(-2.0 * std::log(s) / s);
    spare_ = v * factor;
    has_spare_ = true;
    return u * factor;
  }

  // Standard normal truncated to [-limit, limit] by rejection, so that noise has a hard bound.
  double TruncatedNormal(double limit) {
    double g;
    do {
      g = Normal();
    } while (std::abs(g) > limit);
    return g;
  }

  // Number of failures before the first success of a Bernoulli(p) sequence; p in (0, 1].
  uint32_t Geometric(double p) {
    if (p >= 1.0) return 0;
    const double u = 1.0 - Uniform();  // (0, 1]
    const double k = std::floor(std::log(u) / std::log1p(-p));
    return k > 1e6 ? 1000000u : static_cast<uint32_t>(k);
  }

 private:
  static uint64_t RotateLeft(uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }
  uint64_t state_[4];
  double spare_ = 0.0;
  bool has_spare_ = false;
};

}  // namespace cpfloc::synth
