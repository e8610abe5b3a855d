// Harder versions of a real query, for breaking-point curves: drop a random share of its
// keypoints (fewer detections), and add keypoints at random positions whose descriptors are real
// RootSIFT descriptors of another scene (clutter that is in no map). Deterministic in the seed
// and the query's index.
#pragma once

#include <cstdint>

#include "pipeline/query.h"
#include "synth/descriptor_source.h"
#include "util/status.h"

namespace cpfloc {

struct QueryDegradation {
  double keep_fraction = 1.0;  // share of the query's keypoints kept, uniformly at random; (0, 1]
  // Distractor keypoints added per original keypoint (2: three times as many keypoints, two
  // thirds of them distractors); >= 0. Counted on the original query, before dropping.
  double added_per_keypoint = 0.0;
  uint64_t seed = 1;

  Status Validate() const;  // names the field and the limit
  bool identity() const { return keep_fraction == 1.0 && added_per_keypoint == 0.0; }
};

// The degraded query. Kept and added keypoints are shuffled together (detections come in no
// particular order); a kept keypoint keeps its descriptor. Added keypoints are uniform in the
// image, their descriptors drawn uniformly from the real descriptors of `distractors` (e.g. another
// scene's database, synth::LoadDescriptorSource). At least one keypoint is always kept. Errors:
// invalid options, distractors needed but `distractors` null or without real descriptors.
StatusOr<Query> DegradeQuery(const Query& query, const QueryDegradation& degradation,
                             const synth::DescriptorSource* distractors, uint64_t query_index);

}  // namespace cpfloc
