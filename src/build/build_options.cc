#include "build/build_options.h"

#include <algorithm>
#include <cmath>

namespace cpfloc {

Status BuildOptions::Validate() const {
  if (sparse_dir.empty()) return InvalidArgumentError("--sparse is required (COLMAP model folder)");
  if (database_path.empty()) return InvalidArgumentError("--database is required (COLMAP database)");
  if (out_path.empty()) return InvalidArgumentError("--out is required (model file to write)");
  for (size_t i = 0; i < more_reconstructions.size(); ++i) {
    const ReconstructionInput& input = more_reconstructions[i];
    const std::string which = "reconstruction " + std::to_string(i + 2);
    if (input.sparse_dir.empty()) {
      return InvalidArgumentError(which + ": --sparse is missing (--database '" +
                                  input.database_path + "' has no COLMAP model folder)");
    }
    if (input.database_path.empty()) {
      return InvalidArgumentError(which + ": --database is missing (--sparse '" +
                                  input.sparse_dir + "' has no COLMAP database)");
    }
  }
  if (!std::isfinite(scene_gap_m) || scene_gap_m < 0 || scene_gap_m > 1e7) {
    return InvalidArgumentError("--scene-gap (scene_gap_m) is " + std::to_string(scene_gap_m) +
                                "; must be in [0, 1e7] metres");
  }
  if (signature_bits != 64 && signature_bits != 128) {
    return InvalidArgumentError("--bits (signature_bits) is " + std::to_string(signature_bits) +
                                "; supported values are 64 and 128");
  }
  if (num_words != 0 && (num_words < 2 || num_words > kMaxNumWords)) {
    return InvalidArgumentError("num_words is " + std::to_string(num_words) + " (--words); use 0 (automatic) or a value in [2, " +
                                std::to_string(kMaxNumWords) + "]");
  }
  if (!vocabulary_from.empty() && num_words != 0) {
    return InvalidArgumentError("--words (num_words " + std::to_string(num_words) +
                                ") cannot be combined with --vocabulary-from: the reused "
                                "vocabulary fixes the word count");
  }
  if (!vocabulary_from.empty() && integer_centroids) {
    return InvalidArgumentError("--integer-centroids (integer_centroids true) cannot be combined "
                                "with --vocabulary-from: it rounds a vocabulary this build "
                                "trains, and the reused one is kept as it is");
  }
  if (min_words < 2 || max_words < min_words || max_words > kMaxNumWords) {
    return InvalidArgumentError("min_words / max_words are " + std::to_string(min_words) + " / " +
                                std::to_string(max_words) + "; need 2 <= min_words <= max_words <= " +
                                std::to_string(kMaxNumWords));
  }
  if (descriptors_per_word == 0) return InvalidArgumentError("descriptors_per_word must be >= 1");
  if (build_coarse_probes < 1) {
    return InvalidArgumentError("build_coarse_probes is " + std::to_string(build_coarse_probes) +
                                "; must be >= 1");
  }
  if (kmeans_iterations < 1) return InvalidArgumentError("kmeans_iterations must be >= 1");
  if (num_threads < 1 || num_threads > 256) {
    return InvalidArgumentError("num_threads is " + std::to_string(num_threads) +
                                "; must be in [1, 256]");
  }
  return Status::Ok();
}

std::vector<ReconstructionInput> BuildOptions::Reconstructions() const {
  std::vector<ReconstructionInput> all = {{sparse_dir, database_path}};
  all.insert(all.end(), more_reconstructions.begin(), more_reconstructions.end());
  return all;
}

Status SetReconstructionPairs(const std::vector<std::string>& sparse_dirs,
                              const std::vector<std::string>& database_paths,
                              BuildOptions* options) {
  const size_t pairs = std::max(sparse_dirs.size(), database_paths.size());
  for (size_t i = 0; i < pairs; ++i) {
    const std::string which = "reconstruction " + std::to_string(i + 1) + " of " +
                              std::to_string(pairs);
    if (i >= database_paths.size()) {
      return InvalidArgumentError(which + ": --sparse '" + sparse_dirs[i] +
                                  "' has no --database (" + std::to_string(sparse_dirs.size()) +
                                  " --sparse, " + std::to_string(database_paths.size()) +
                                  " --database; give them in pairs, in the same order)");
    }
    if (i >= sparse_dirs.size()) {
      return InvalidArgumentError(which + ": --database '" + database_paths[i] +
                                  "' has no --sparse (" + std::to_string(sparse_dirs.size()) +
                                  " --sparse, " + std::to_string(database_paths.size()) +
                                  " --database; give them in pairs, in the same order)");
    }
  }
  options->sparse_dir = pairs > 0 ? sparse_dirs[0] : "";
  options->database_path = pairs > 0 ? database_paths[0] : "";
  options->more_reconstructions.clear();
  for (size_t i = 1; i < pairs; ++i) {
    options->more_reconstructions.push_back({sparse_dirs[i], database_paths[i]});
  }
  return Status::Ok();
}

uint32_t MaxAutomaticWords(const BuildOptions& options, uint64_t num_points) {
  if (options.max_words_points == 0 || num_points <= options.max_words_points) {
    return options.max_words;
  }
  const double growth = std::cbrt(std::pow(static_cast<double>(num_points) /
                                               static_cast<double>(options.max_words_points),
                                           2.0));
  const double words = std::round(options.max_words * growth);
  return static_cast<uint32_t>(std::min(words, static_cast<double>(kMaxNumWords)));
}

uint32_t ChooseNumWords(const BuildOptions& options, uint64_t num_descriptors,
                        uint64_t num_points) {
  if (options.num_words != 0) return options.num_words;
  const uint64_t by_data = num_descriptors / options.descriptors_per_word;
  return static_cast<uint32_t>(std::clamp<uint64_t>(by_data, options.min_words,
                                                    MaxAutomaticWords(options, num_points)));
}

}  // namespace cpfloc
