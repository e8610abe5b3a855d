#include "synth/descriptor_source.h"

#include <algorithm>
#include <cmath>

#include "util/descriptor.h"

namespace cpfloc::synth {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr uint64_t kTagPrototype = 0x70726f746fULL;  // "proto"
constexpr uint64_t kTagReuse = 0x7265757365ULL;      // "reuse"
// Beyond 8 x the real descriptors, prototypes repeat; this much extra noise (unit-L2 space, about
// twice the default observation noise) keeps the repeats apart.
constexpr double kReuseNoise = 0.025;

}  // namespace

void GenerateRootSiftLike(Rng& rng, uint8_t* out) {
  // Gradient histograms of a patch: one dominant orientation shared loosely by all cells (an
  // edge or corner crosses the patch), a second one in some cells, energy peaking at the centre
  // (SIFT's Gaussian window) and varying a lot between cells.
  float sift[128];
  const double main_orientation = rng.Uniform(0, 2 * kPi);
  const double second_orientation = main_orientation + rng.Uniform(0.5, 2.5);
  for (int row = 0; row < 4; ++row) {
    for (int col = 0; col < 4; ++col) {
      const double dr = row - 1.5, dc = col - 1.5;
      const double window = std::exp(-(dr * dr + dc * dc) / 8.0);
      // Exponential energy (Gamma shape 1): some cells nearly empty, a few dominant.
      const double energy = window * -std::log(std::max(1e-12, rng.Uniform()));
      const double theta = main_orientation + 0.7 * rng.Normal();
      const bool two_peaks = rng.Uniform() < 0.5;
      const double concentration = rng.Uniform(1.5, 6.0);
      for (int bin = 0; bin < 8; ++bin) {
        const double angle = bin * kPi / 4.0;
        double h = std::exp(concentration * (std::cos(angle - theta) - 1.0));
        if (two_peaks) h += 0.6 * std::exp(concentration * (std::cos(angle - second_orientation) - 1.0));
        h += 0.02 * rng.Uniform();
        sift[(row * 4 + col) * 8 + bin] = static_cast<float>(energy * h);
      }
    }
  }
  // SIFT's normalisation: unit L2, clip at 0.2, renormalise (RootSIFT below renormalises in L1).
  double norm = 0.0;
  for (float v : sift) norm += static_cast<double>(v) * v;
  norm = std::sqrt(std::max(norm, 1e-30));
  for (float& v : sift) v = static_cast<float>(std::min(0.2, v / norm));
  SiftToRootSift(sift, out);
}

void PerturbDescriptor(const uint8_t* prototype, double sigma, Rng& rng, uint8_t* out) {
  float squared[128];
  for (int i = 0; i < 128; ++i) {
    const double value = std::max(0.0, prototype[i] / 512.0 + sigma * rng.Normal());
    squared[i] = static_cast<float>(value * value);  // back to the SIFT (L1) domain
  }
  SiftToRootSift(squared, out);
}

void TransformDescriptor(const uint8_t* in, int variant, uint8_t* out) {
  const int rotations = variant & 3;
  const bool mirror = (variant & 4) != 0;
  for (int row = 0; row < 4; ++row) {
    for (int col = 0; col < 4; ++col) {
      for (int bin = 0; bin < 8; ++bin) {
        int r = row, c = col, b = bin;
        if (mirror) {  // x -> -x: columns reversed, angle -> pi - angle
          c = 3 - c;
          b = (12 - b) % 8;
        }
        for (int k = 0; k < rotations; ++k) {  // 90 degrees: cells turn, bins shift by 2
          const int old_r = r;
          r = c;
          c = 3 - old_r;
          b = (b + 2) % 8;
        }
        out[(r * 4 + c) * 8 + b] = in[(row * 4 + col) * 8 + bin];
      }
    }
  }
}

DescriptorSource::DescriptorSource(std::vector<uint8_t> real_descriptors, uint64_t seed)
    : real_(std::move(real_descriptors)) {
  const uint64_t count = real_.size() / 128;
  order_.resize(count);
  for (uint64_t i = 0; i < count; ++i) order_[i] = static_cast<uint32_t>(i);
  Rng rng(StreamSeed(seed, kTagPrototype, ~0ULL));
  for (uint64_t i = count; i > 1; --i) std::swap(order_[i - 1], order_[rng.UniformIndex(i)]);
}

void DescriptorSource::Prototype(uint64_t index, uint64_t seed, uint8_t* out) const {
  if (real_.empty()) {
    Rng rng(StreamSeed(seed, kTagPrototype, index));
    GenerateRootSiftLike(rng, out);
    return;
  }
  const uint64_t count = order_.size();
  const uint8_t* real = real_.data() + static_cast<size_t>(order_[index % count]) * 128;
  TransformDescriptor(real, static_cast<int>((index / count) % 8), out);
  if (index >= 8 * count) {
    Rng rng(StreamSeed(seed, kTagReuse, index));
    PerturbDescriptor(out, kReuseNoise, rng, out);
  }
}

}  // namespace cpfloc::synth
