#include "util/descriptor.h"

#include <algorithm>
#include <cmath>

namespace cpfloc {

void SiftToRootSift(const float* sift, uint8_t* root_sift) {
  double l1 = 0.0;
  for (int i = 0; i < kDescriptorDim; ++i) l1 += std::abs(sift[i]);
  if (l1 <= 0.0) {
    std::fill(root_sift, root_sift + kDescriptorDim, uint8_t{0});
    return;
  }
  for (int i = 0; i < kDescriptorDim; ++i) {
    const double v = std::sqrt(std::abs(sift[i]) / l1);
    root_sift[i] = static_cast<uint8_t>(std::min(255.0, std::floor(512.0 * v + 0.5)));
  }
}

void SiftToRootSift(const uint8_t* sift, uint8_t* root_sift) {
  float as_float[kDescriptorDim];
  for (int i = 0; i < kDescriptorDim; ++i) as_float[i] = static_cast<float>(sift[i]);
  SiftToRootSift(as_float, root_sift);
}

// RootSIFT is the square root of a distribution, flatter than the L2-normalised SIFT vector it
// came from, so its L1/L2 ratio is higher (threshold: descriptor.h).
DescriptorKind DetectDescriptorKind(std::span<const uint8_t> descriptors, size_t count) {
  constexpr double kRatioThreshold = kRootSiftL1L2Threshold;
  size_t root_votes = 0, sift_votes = 0;
  for (size_t d = 0; d < count; ++d) {
    const double ratio = DescriptorL1L2Ratio(descriptors.data() + d * kDescriptorDim);
    if (ratio <= 0.0) continue;
    if (ratio >= kRatioThreshold) ++root_votes;
    else ++sift_votes;
  }
  return root_votes >= sift_votes ? DescriptorKind::kRootSift : DescriptorKind::kSift;
}

double DescriptorL1L2Ratio(const uint8_t* x) {
  // Integer sums (exact, as the double ones were; at most 128 x 255^2) vectorize.
  uint32_t l1 = 0, l2 = 0;
  for (int i = 0; i < kDescriptorDim; ++i) {
    l1 += x[i];
    l2 += static_cast<uint32_t>(x[i]) * x[i];
  }
  return l2 > 0 ? static_cast<double>(l1) / std::sqrt(static_cast<double>(l2)) : 0.0;
}

}  // namespace cpfloc
