// Typed read-only views into a loaded model. They point into the memory mapping (or into a
// ModelContent for tests) and are valid while the owning Model lives. Everything here has been
// validated at load: the request path may index without checks.
#pragma once

#include <cstdint>
#include <span>
#include <string_view>
#include <vector>

namespace cpfloc {

struct VocabularyView {
  uint32_t num_coarse = 0;
  uint32_t num_words = 0;
  // Each centroid set is either float or, when every value is an integer in [0, 255] (trained
  // with integer centroids; format v3 stores it so), uint8: exactly one of the two spans is set.
  std::span<const float> coarse_centroids;        // num_coarse x 128
  std::span<const uint8_t> coarse_centroids8;     // num_coarse x 128
  std::span<const uint32_t> coarse_word_offsets;  // num_coarse + 1
  std::span<const float> word_centroids;          // num_words x 128
  std::span<const uint8_t> word_centroids8;       // num_words x 128

  // Values stored, whichever the type.
  size_t coarse_centroid_values() const { return coarse_centroids.size() + coarse_centroids8.size(); }
  size_t word_centroid_values() const { return word_centroids.size() + word_centroids8.size(); }
  // The centroids as floats (a copy; exact for both types). For building, not the request path.
  std::vector<float> CoarseCentroidsAsFloat() const { return AsFloat(coarse_centroids, coarse_centroids8); }
  std::vector<float> WordCentroidsAsFloat() const { return AsFloat(word_centroids, word_centroids8); }

 private:
  static std::vector<float> AsFloat(std::span<const float> floats, std::span<const uint8_t> bytes) {
    return floats.empty() ? std::vector<float>(bytes.begin(), bytes.end())
                          : std::vector<float>(floats.begin(), floats.end());
  }
};

struct HammingEmbeddingView {
  uint32_t signature_bits = 64;        // B
  uint32_t words_per_signature = 1;    // B / 64
  std::span<const float> projection;   // B x 128
  std::span<const float> thresholds;   // num_words x B
};

struct InvertedFileView {
  uint32_t num_words = 0;
  uint32_t words_per_signature = 1;              // uint64 words per signature (B / 64)
  std::span<const uint32_t> word_entry_offsets;  // num_words + 1
  std::span<const uint32_t> entry_point_ids;
  std::span<const uint64_t> entry_signatures;    // num_entries * words_per_signature

  // Entries of `word` are [begin, end).
  uint32_t begin(uint32_t word) const { return word_entry_offsets[word]; }
  uint32_t end(uint32_t word) const { return word_entry_offsets[word + 1]; }
  const uint64_t* signature(uint32_t entry) const {
    return entry_signatures.data() + static_cast<size_t>(entry) * words_per_signature;
  }
};

// Image indices are stored as uint16 when the model has at most 65,535 images, else uint32,
// keeping visibility near 2 bytes per observation (model/format.h).
struct VisibilityView {
  uint32_t num_points = 0;
  uint32_t num_images = 0;
  std::span<const uint32_t> point_image_offsets;  // num_points + 1
  std::span<const uint16_t> point_image_ids16;    // used when non-empty
  std::span<const uint32_t> point_image_ids32;    // used otherwise
  std::span<const uint32_t> image_num_points;     // num_images: |P^d|

  uint32_t num_images_of(uint32_t point) const {
    return point_image_offsets[point + 1] - point_image_offsets[point];
  }
  template <typename F>
  void ForEachImage(uint32_t point, F&& f) const {
    const uint32_t b = point_image_offsets[point], e = point_image_offsets[point + 1];
    if (!point_image_ids16.empty()) {
      for (uint32_t i = b; i < e; ++i) f(static_cast<uint32_t>(point_image_ids16[i]));
    } else {
      for (uint32_t i = b; i < e; ++i) f(point_image_ids32[i]);
    }
  }
};

struct PointsView {
  uint32_t num_points = 0;
  double origin[3] = {0, 0, 0};
  std::span<const float> offsets_xyz;  // num_points x 3; world position = origin + offset
};

}  // namespace cpfloc
