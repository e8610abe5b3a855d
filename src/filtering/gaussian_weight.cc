#include "filtering/gaussian_weight.h"

#include <cmath>

namespace cpfloc {

GaussianWeight::GaussianWeight(double sigma, uint32_t hamming_threshold) {
  for (uint32_t h = 0; h <= kMaxSignatureBits; ++h)
    table_[h] = Evaluate(h, sigma, hamming_threshold);
}

double GaussianWeight::Evaluate(uint32_t h, double sigma, uint32_t hamming_threshold) {
  if (h > hamming_threshold || !(sigma > 0)) return 0.0;
  const double hd = static_cast<double>(h);
  if (hd <= 0.5 * sigma) return 4.0 * std::exp(-0.25);
  const double ratio = hd / sigma;
  return std::exp(-ratio * ratio) / (ratio * ratio);
}

}  // namespace cpfloc
