// `cpfloc build`: turns a COLMAP reconstruction and its feature database into a compact model.
#pragma once

#include <string>

#include "build/build_options.h"
#include "model/model_content.h"
#include "util/status.h"

namespace cpfloc {

struct BuildReport {
  uint32_t num_points = 0;
  uint32_t num_images = 0;
  uint64_t num_observations = 0;
  uint64_t num_entries = 0;
  uint32_t num_words = 0;
  std::string descriptor_kind;  // "rootsift" or "sift (converted)"
  std::string vocabulary_source;  // "trained on N descriptors" or "from MODEL"
  double seconds_reading = 0, seconds_vocabulary = 0, seconds_assignment = 0,
         seconds_embedding = 0, seconds_writing = 0, seconds_total = 0;
};

// Computes the model content from the inputs named in `options` (everything but writing).
StatusOr<ModelContent> BuildModelContent(const BuildOptions& options, BuildReport* report);

// BuildModelContent + WriteModel to options.out_path. On failure no file is left at out_path.
StatusOr<BuildReport> BuildModel(const BuildOptions& options);

}  // namespace cpfloc
