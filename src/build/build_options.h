// Options of `cpfloc build`: COLMAP reconstruction + feature database -> compact model file.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "colmap/reconstruction_io.h"
#include "util/status.h"

namespace cpfloc {

enum class DescriptorInput { kAuto, kRootSift, kSift };

// The largest vocabulary --words accepts: ten times the paper's largest K (10,000, Dubrovnik).
// Larger values only made k-means run for minutes and stop short of the count asked.
inline constexpr uint32_t kMaxNumWords = 100000;

// One reconstruction of a map: a COLMAP sparse model and the database it was built from.
struct ReconstructionInput {
  std::string sparse_dir;
  std::string database_path;
};

struct BuildOptions {
  // The first reconstruction (`--sparse A --database A.db`): it keeps its frame and its ids, so
  // its queries' reference poses stay valid in the model.
  std::string sparse_dir;     // COLMAP sparse model folder (text or binary)
  std::string database_path;  // COLMAP SQLite database with the map images' features
  // Further reconstructions served as one map with the first (`--sparse B --database B.db ...`,
  // city tiles built separately): each is translated so that no two scenes' bounding boxes
  // (points and camera centres) come closer than scene_gap_m, and its point / image / camera
  // ids are shifted past those of the reconstructions before it.
  std::vector<ReconstructionInput> more_reconstructions;
  double scene_gap_m = 1000.0;
  std::string out_path;       // model file to write (atomically)
  colmap::ModelFormat sparse_format = colmap::ModelFormat::kAuto;
  // RootSIFT is COLMAP's default; plain SIFT is converted (METHOD.md "descriptors").
  DescriptorInput descriptor_input = DescriptorInput::kAuto;

  // Vocabulary (METHOD.md "vocabulary"): K words, 0 = automatic: the paper's 10,000 for large
  // maps, fewer for small ones so that each word keeps about `descriptors_per_word` training
  // descriptors, more for maps beyond Dubrovnik's size (see ChooseNumWords).
  uint32_t num_words = 0;  // at most kMaxNumWords
  // Beyond the paper, which has no small maps: its 10k-word vocabularies for 1.5-1.9 M points
  // hold hundreds of descriptors per word. 100 halves a small map's vocabulary and thresholds
  // against 50, every real query as before; on the hard curves it gains where matches are scarce
  // or split and loses a few points at extreme descriptor noise; 200 loses heavy clutter with an
  // unknown focal (docs/BENCHMARKS.md "Vocabulary density (session 15)").
  uint32_t descriptors_per_word = 100;
  uint32_t max_words = 10000;  // K of the paper (Dubrovnik)
  uint32_t min_words = 256;
  // Beyond the paper: above this many map points the automatic K's cap grows as
  // max_words * (points / max_words_points)^(2/3), the K that balances quantization (~sqrt(K))
  // against the inverted lists' length (~entries / K); 1.89 M = the paper's Dubrovnik, so K stays
  // 10,000 up to its size. 0 = the paper's fixed cap at any size.
  uint64_t max_words_points = 1'890'000;
  size_t max_training_descriptors = 2'000'000;  // k-means trains on a sample of this size
  int kmeans_iterations = 15;
  // Beyond the paper, off: centroids rounded to the descriptors' uint8 grid
  // (VocabularyTrainingOptions::integer_centroids).
  bool integer_centroids = false;
  // Coarse cells searched when assigning the map's descriptors to words.
  int build_coarse_probes = 4;
  // Reuse the vocabulary (and projection) of another model instead of training one; one general
  // vocabulary can serve many maps, as the paper does for Dubrovnik.
  std::string vocabulary_from;

  // Hamming embedding (METHOD.md): B bits, projection seed (stored in the model).
  uint32_t signature_bits = 64;
  uint64_t projection_seed = 20190601;
  uint64_t seed = 1;  // k-means seed

  int num_threads = 2;

  Status Validate() const;
  // The first reconstruction followed by more_reconstructions.
  std::vector<ReconstructionInput> Reconstructions() const;
};

// Pairs the i-th --sparse with the i-th --database (the command line's repeated pairs) into
// options->sparse_dir / database_path and more_reconstructions. A pair with a missing half is an
// error naming the unpaired argument.
Status SetReconstructionPairs(const std::vector<std::string>& sparse_dirs,
                              const std::vector<std::string>& database_paths,
                              BuildOptions* options);

// The automatic vocabulary size for a map with `num_descriptors` descriptors and `num_points`
// points: num_words when set, else num_descriptors / descriptors_per_word clamped to
// [min_words, MaxAutomaticWords(num_points)].
uint32_t ChooseNumWords(const BuildOptions& options, uint64_t num_descriptors,
                        uint64_t num_points);
// The automatic K's cap: max_words up to max_words_points points (or when that is 0), then
// max_words * (num_points / max_words_points)^(2/3), at most kMaxNumWords.
uint32_t MaxAutomaticWords(const BuildOptions& options, uint64_t num_points);

}  // namespace cpfloc
