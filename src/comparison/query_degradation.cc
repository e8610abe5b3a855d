#include "comparison/query_degradation.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <string>
#include <vector>

#include "synth/random.h"

namespace cpfloc {
namespace {

constexpr uint64_t kTagDegradation = 0x6465677261ULL;  // "degra"

}  // namespace

Status QueryDegradation::Validate() const {
  if (!(keep_fraction > 0.0 && keep_fraction <= 1.0)) {
    return InvalidArgumentError("keep_fraction is " + std::to_string(keep_fraction) +
                                "; must be in (0, 1]");
  }
  if (!(added_per_keypoint >= 0.0 && added_per_keypoint <= 1000.0)) {
    return InvalidArgumentError("added_per_keypoint is " + std::to_string(added_per_keypoint) +
                                "; must be in [0, 1000]");
  }
  return Status::Ok();
}

StatusOr<Query> DegradeQuery(const Query& query, const QueryDegradation& degradation,
                             const synth::DescriptorSource* distractors, uint64_t query_index) {
  CPFLOC_RETURN_IF_ERROR(degradation.Validate());
  const size_t n = query.keypoints_xy.size() / 2;
  const uint64_t num_distractors = distractors == nullptr ? 0 : distractors->num_real_descriptors();
  const size_t num_kept = std::clamp<size_t>(
      static_cast<size_t>(std::llround(degradation.keep_fraction * static_cast<double>(n))), 1, n);
  const size_t num_added =
      static_cast<size_t>(std::llround(degradation.added_per_keypoint * static_cast<double>(n)));
  if (num_added > 0 && num_distractors == 0) {
    return InvalidArgumentError("added_per_keypoint is " + std::to_string(degradation.added_per_keypoint) +
                                " but no real distractor descriptors were given");
  }
  synth::Rng rng(synth::StreamSeed(degradation.seed, kTagDegradation, query_index));
  // Which keypoints stay: a partial Fisher-Yates shuffle of the indices.
  std::vector<uint32_t> kept(n);
  std::iota(kept.begin(), kept.end(), 0u);
  for (size_t i = 0; i < num_kept; ++i) std::swap(kept[i], kept[i + rng.UniformIndex(n - i)]);
  kept.resize(num_kept);
  std::sort(kept.begin(), kept.end());
  // Slots: kept keypoints and distractors interleaved in a random order.
  const size_t total = num_kept + num_added;
  std::vector<uint32_t> slot(total);
  std::iota(slot.begin(), slot.end(), 0u);
  for (size_t s = total; s > 1; --s) std::swap(slot[s - 1], slot[rng.UniformIndex(s)]);

  Query degraded;
  degraded.image_width = query.image_width;
  degraded.image_height = query.image_height;
  degraded.intrinsics = query.intrinsics;
  degraded.keypoints_xy.resize(2 * total);
  degraded.descriptors.resize(128 * total);
  for (size_t j = 0; j < num_kept; ++j) {
    const uint32_t from = kept[j], to = slot[j];
    degraded.keypoints_xy[2 * to] = query.keypoints_xy[2 * from];
    degraded.keypoints_xy[2 * to + 1] = query.keypoints_xy[2 * from + 1];
    std::copy_n(query.descriptors.data() + 128ull * from, 128, degraded.descriptors.data() + 128ull * to);
  }
  const double width = query.image_width, height = query.image_height;
  for (size_t j = num_kept; j < total; ++j) {
    const uint32_t to = slot[j];
    degraded.keypoints_xy[2 * to] = static_cast<float>(rng.Uniform(0.5, std::max(0.5, width - 0.5)));
    degraded.keypoints_xy[2 * to + 1] = static_cast<float>(rng.Uniform(0.5, std::max(0.5, height - 0.5)));
    // Indices below the count are the real descriptors themselves (no symmetry, no noise).
    distractors->Prototype(rng.UniformIndex(num_distractors), degradation.seed,
                           degraded.descriptors.data() + 128ull * to);
  }
  return degraded;
}

}  // namespace cpfloc
