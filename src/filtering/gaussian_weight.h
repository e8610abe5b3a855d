// METHOD.md step 4 / paper Eq. 4: the aggregated Gaussian weight of a Hamming distance,
//   w(h) = (sigma/h)^2 exp(-(h/sigma)^2)   for 0.5 sigma < h <= tau
//          4 exp(-0.25)                    for h <= 0.5 sigma (h = 0 included: see below)
//          0                               for h > tau
// The paper's middle case reads 0 < h <= 0.5 sigma, which would give an exact match (h = 0) the
// weight 0; an exact match is the best match, so h = 0 takes the plateau value 4 exp(-0.25) (the
// value of the first case at h = 0.5 sigma, so w is continuous there).
#pragma once

#include <array>
#include <cstdint>

namespace cpfloc {

inline constexpr uint32_t kMaxSignatureBits = 128;

class GaussianWeight {
 public:
  // Precomputes w(h) for every h in [0, kMaxSignatureBits].
  GaussianWeight(double sigma, uint32_t hamming_threshold);

  double operator()(uint32_t h) const { return h <= kMaxSignatureBits ? table_[h] : 0.0; }

  // The closed form, for tests and for the table.
  static double Evaluate(uint32_t h, double sigma, uint32_t hamming_threshold);

 private:
  std::array<double, kMaxSignatureBits + 1> table_{};
};

}  // namespace cpfloc
