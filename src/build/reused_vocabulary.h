// The vocabulary (and Hamming-embedding projection) of another model, for
// `cpfloc build --vocabulary-from MODEL`.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "model/model_content.h"
#include "util/status.h"

namespace cpfloc {

struct ReusedVocabulary {
  uint32_t num_words = 0;
  std::vector<float> coarse_centroids;        // num_coarse x 128
  std::vector<uint32_t> coarse_word_offsets;  // num_coarse + 1
  std::vector<float> word_centroids;          // num_words x 128
  uint32_t signature_bits = 0;                // of `projection`
  uint64_t projection_seed = 0;
  std::vector<float> projection;              // signature_bits x 128

  // Moves the vocabulary into `content` (the projection is taken separately: it serves only a
  // model of the same signature_bits).
  void MoveVocabularyInto(ModelContent& content);
};

// Opens `model_path` with full validation (structure and checksums) and copies out only its
// vocabulary and projection, not its inverted file or points. Called before the map is read so
// that a missing, unreadable or corrupt model fails at once; errors start with
// "--vocabulary-from '<path>'".
StatusOr<ReusedVocabulary> LoadReusedVocabulary(const std::string& model_path);

}  // namespace cpfloc
