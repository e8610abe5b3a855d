#include "build/build_options.h"

#include <algorithm>

namespace cpfloc {

Status BuildOptions::Validate() const {
  if (sparse_dir.empty()) return InvalidArgumentError("--sparse is required (COLMAP model folder)");
  if (database_path.empty()) return InvalidArgumentError("--database is required (COLMAP database)");
  if (out_path.empty()) return InvalidArgumentError("--out is required (model file to write)");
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

uint32_t ChooseNumWords(const BuildOptions& options, uint64_t num_descriptors) {
  if (options.num_words != 0) return options.num_words;
  const uint64_t by_data = num_descriptors / options.descriptors_per_word;
  return static_cast<uint32_t>(
      std::clamp<uint64_t>(by_data, options.min_words, options.max_words));
}

}  // namespace cpfloc
