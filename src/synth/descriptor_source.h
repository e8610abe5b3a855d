// Synthetic RootSIFT descriptors: per-point prototypes, either generated (4x4 cells x 8
// orientation bins of smoothly varying gradient histograms, SIFT-clipped, then RootSIFT) or taken
// from a real database, and per-observation noise. All outputs are 128 uint8 RootSIFT values
// quantised like COLMAP (L1-normalise, sqrt, round(512 v) capped at 255).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "synth/random.h"
#include "util/status.h"

namespace cpfloc::synth {

// A RootSIFT-like vector drawn from `rng`.
void GenerateRootSiftLike(Rng& rng, uint8_t* out);

// out = RootSIFT(max(0, prototype / 512 + sigma * g)), g standard normal per dimension: the noise
// is added in unit-L2 RootSIFT space, then the vector is re-normalised and quantised. out may
// alias prototype.
void PerturbDescriptor(const uint8_t* prototype, double sigma, Rng& rng, uint8_t* out);

// One of the 8 symmetries of the 4x4 cell grid (rotations by 90 degrees, mirror) applied to a
// descriptor laid out as (row, column, orientation bin): a different but equally realistic vector.
void TransformDescriptor(const uint8_t* in, int variant, uint8_t* out);

class DescriptorSource {
 public:
  // Generated prototypes.
  DescriptorSource() = default;
  // Prototypes from real RootSIFT descriptors (count x 128), visited in a seeded random order.
  DescriptorSource(std::vector<uint8_t> real_descriptors, uint64_t seed);

  bool uses_real_descriptors() const { return !real_.empty(); }
  uint64_t num_real_descriptors() const { return real_.size() / 128; }
  // How many distinct prototypes exist before they repeat (with extra noise): unbounded (0) for
  // generated ones, 8 x the real descriptors otherwise.
  uint64_t distinct_prototypes() const { return 8 * num_real_descriptors(); }

  // Prototype number `index` (deterministic in index and seed).
  void Prototype(uint64_t index, uint64_t seed, uint8_t* out) const;

 private:
  std::vector<uint8_t> real_;
  std::vector<uint32_t> order_;
};

// Reads every descriptor of a COLMAP database (converted to RootSIFT if it holds plain SIFT).
// Errors name the file.
StatusOr<DescriptorSource> LoadDescriptorSource(const std::string& database_path, uint64_t seed);

}  // namespace cpfloc::synth
