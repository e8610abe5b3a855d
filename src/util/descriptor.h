// SIFT / RootSIFT descriptors: 128 uint8 values. See METHOD.md "descriptors".
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>

namespace cpfloc {

inline constexpr int kDescriptorDim = 128;

// Converts one SIFT descriptor (any non-negative float scale) to RootSIFT quantised like COLMAP:
// L1-normalise, element-wise sqrt, round(512 * v) capped at 255.
void SiftToRootSift(const float* sift, uint8_t* root_sift);
// Same for uint8 SIFT input (COLMAP's l2 normalisation: round(512 * v) of the L2-normalised vector).
void SiftToRootSift(const uint8_t* sift, uint8_t* root_sift);

enum class DescriptorKind { kRootSift, kSift };

// Guesses whether uint8 descriptors are RootSIFT or plain L2-normalised SIFT. Both have an L2
// norm of about 512; RootSIFT is flatter, so its L1/L2 ratio is higher. Majority vote over the
// `count` descriptors given.
// L1/L2 ratio separating RootSIFT (above) from L2 SIFT (below). On the castle map the median
// ratio is 8.7 for its RootSIFT descriptors and 6.6 for the same descriptors turned back into
// L2 SIFT; 7.6 lies between, and the majority vote over many descriptors is robust to overlap.
inline constexpr double kRootSiftL1L2Threshold = 7.6;

DescriptorKind DetectDescriptorKind(std::span<const uint8_t> descriptors, size_t count);

// L1 / L2 of one descriptor (0 for an all-zero one), the statistic DetectDescriptorKind votes on.
double DescriptorL1L2Ratio(const uint8_t* descriptor);

}  // namespace cpfloc
