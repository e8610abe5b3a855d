// Writes a synthetic scene in the layout of ../shared/datasets/strecha_castle_p30:
//   OUT/map/{cameras,images,points3D}.{txt|bin}, map/database.db (keypoint rows = points2D, same
//   order), map/map_image_list.txt,
//   OUT/queries/{query_list.txt, queries_with_intrinsics.txt, reference_poses.txt,
//   query_features.db, true_correspondences.txt},
//   OUT/SYNTH.md and OUT/synth_options.json (options, seed, counts). With
//   SynthOptions::queries_only, no map/.
#pragma once

#include <string>

#include "synth/synth_options.h"
#include "synth/synthetic_scene.h"
#include "util/status.h"

namespace cpfloc::synth {

// Refuses an existing non-empty out_dir. Everything is written into `out_dir.tmp-<pid>` and
// renamed at the end, so a failure leaves nothing behind. `options` picks text / binary and is
// recorded in synth_options.json.
Status WriteSyntheticDataset(const SyntheticScene& scene, const SynthOptions& options,
                             const std::string& out_dir);

// GenerateScene + WriteSyntheticDataset, with progress and timings logged.
Status RunSynth(const SynthOptions& options, const std::string& out_dir);

}  // namespace cpfloc::synth
