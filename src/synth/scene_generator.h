// `cpfloc synth`'s generator: a city of building blocks, map cameras in its streets, 3D points on
// the façades observed by several map images with geometrically consistent visibility, and
// queries near (not at) map cameras. Deterministic in SynthOptions::seed, whatever the threads.
#pragma once

#include "synth/synthetic_scene.h"
#include "util/status.h"

namespace cpfloc::synth {

// Validates the options, then builds the scene in memory (about 0.5 KB per point). Reports
// progress through cpfloc::Progress.
StatusOr<SyntheticScene> GenerateScene(const SynthOptions& options);

// Keypoints (x, y and an affine shape whose scale follows the point's depth) and descriptors
// (prototype + noise for observations, fresh prototypes for outliers) of one map image, in the
// order of its points2D. Same output on every call.
StatusOr<ImageFeatures> MapImageFeatures(const SyntheticScene& scene, uint32_t image_id);

}  // namespace cpfloc::synth
