// The full-descriptor representation of Active Search (Sattler et al.) that the paper compares
// its memory against (Table 5): per (3D point, visual word) the 128-byte integer mean of the
// point's descriptors assigned to that word, in an inverted file over the same vocabulary, plus
// the 3D points. Built from the same COLMAP reconstruction + database as the compact model and
// with the compact model's vocabulary, so the two differ only in how descriptors are stored.
#pragma once

#include <array>
#include <map>
#include <cstdint>
#include <string>
#include <vector>

#include "build/build_options.h"
#include "model/model_content.h"
#include "model/views.h"
#include "util/status.h"

namespace cpfloc {

struct FullDescriptorMemory {
  uint64_t vocabulary_bytes = 0;   // coarse + word centroids and coarse offsets (float)
  uint64_t descriptor_bytes = 0;   // num_entries x 128
  uint64_t entry_point_id_bytes = 0;
  uint64_t word_offset_bytes = 0;
  uint64_t point_bytes = 0;        // float offsets + the double origin
  uint64_t total_bytes() const {
    return vocabulary_bytes + descriptor_bytes + entry_point_id_bytes + word_offset_bytes + point_bytes;
  }
};

struct FullDescriptorModel {
  // The vocabulary, copied from the compact model.
  uint32_t num_words = 0;
  std::vector<float> coarse_centroids;
  std::vector<uint32_t> coarse_word_offsets;
  std::vector<float> word_centroids;
  // Inverted file: entries of word w are [word_entry_offsets[w], word_entry_offsets[w + 1]).
  std::vector<uint32_t> word_entry_offsets;
  std::vector<uint32_t> entry_point_ids;
  std::vector<uint8_t> entry_descriptors;  // num_entries x 128, RootSIFT integer means
  // Points: the compact model's indices, position = origin + offset.
  std::array<double, 3> origin{0, 0, 0};
  std::vector<float> point_offsets_xyz;

  uint64_t num_entries() const { return entry_point_ids.size(); }
  uint32_t num_points() const { return static_cast<uint32_t>(point_offsets_xyz.size() / 3); }
  VocabularyView vocabulary() const {
    VocabularyView view;
    view.num_coarse =
        coarse_word_offsets.empty() ? 0u : static_cast<uint32_t>(coarse_word_offsets.size() - 1);
    view.num_words = num_words;
    view.coarse_centroids = coarse_centroids;
    view.coarse_word_offsets = coarse_word_offsets;
    view.word_centroids = word_centroids;
    return view;
  }
  // Exactly the bytes of the arrays above (what a file holding them would need, without
  // headers; centroid sets that are all bytes counted as uint8, as the compact format stores
  // them): the memory the comparison reports.
  FullDescriptorMemory Memory() const;
};

// Reads the observations of `options.sparse_dir` / `options.database_path` (SIFT converted to
// RootSIFT as `cpfloc build` does), assigns each descriptor to its word with `compact`'s
// vocabulary (options.build_coarse_probes, as the build) and averages per (point, word).
// `compact` must have been built from the same reconstruction: points are matched by COLMAP id
// (an error names an unknown id).
StatusOr<FullDescriptorModel> BuildFullDescriptorModel(const BuildOptions& options,
                                                       const ModelContent& compact);

}  // namespace cpfloc
