// Tiny InvertedFileView / VisibilityView fixtures built from std::vectors, for the matching and
// filtering tests. The fixture owns the arrays; the views point into them.
#pragma once

#include <cstdint>
#include <utility>
#include <vector>

#include "matching/match.h"
#include "model/views.h"

namespace cpfloc::testing {

struct InvertedFileFixture {
  std::vector<uint32_t> offsets;
  std::vector<uint32_t> point_ids;
  std::vector<uint64_t> signatures;
  InvertedFileView view;

  // words[w] = list of (point id, signature words...) entries of word w.
  struct Entry {
    uint32_t point_id;
    std::vector<uint64_t> signature;
  };
  InvertedFileFixture(const std::vector<std::vector<Entry>>& words, uint32_t words_per_signature) {
    offsets.push_back(0);
    for (const auto& entries : words) {
      for (const Entry& e : entries) {
        point_ids.push_back(e.point_id);
        for (uint32_t i = 0; i < words_per_signature; ++i) {
          signatures.push_back(i < e.signature.size() ? e.signature[i] : 0);
        }
      }
      offsets.push_back(static_cast<uint32_t>(point_ids.size()));
    }
    view.num_words = static_cast<uint32_t>(words.size());
    view.words_per_signature = words_per_signature;
    view.word_entry_offsets = offsets;
    view.entry_point_ids = point_ids;
    view.entry_signatures = signatures;
  }
  InvertedFileFixture(const InvertedFileFixture&) = delete;
  InvertedFileFixture& operator=(const InvertedFileFixture&) = delete;
};

struct VisibilityFixture {
  std::vector<uint32_t> offsets;
  std::vector<uint32_t> image_ids;
  std::vector<uint16_t> image_ids16;
  std::vector<uint32_t> image_num_points;
  VisibilityView view;

  // point_images[p] = images observing point p; |P^d| is counted from them unless given.
  VisibilityFixture(const std::vector<std::vector<uint32_t>>& point_images, uint32_t num_images,
                    std::vector<uint32_t> num_points_per_image = {}, bool use_uint16 = false) {
    offsets.push_back(0);
    image_num_points.assign(num_images, 0);
    for (const auto& images : point_images) {
      for (uint32_t d : images) {
        image_ids.push_back(d);
        image_ids16.push_back(static_cast<uint16_t>(d));
        if (d < num_images) image_num_points[d] += 1;
      }
      offsets.push_back(static_cast<uint32_t>(image_ids.size()));
    }
    if (!num_points_per_image.empty()) image_num_points = std::move(num_points_per_image);
    view.num_points = static_cast<uint32_t>(point_images.size());
    view.num_images = num_images;
    view.point_image_offsets = offsets;
    if (use_uint16) {
      view.point_image_ids16 = image_ids16;
    } else {
      view.point_image_ids32 = image_ids;
    }
    view.image_num_points = image_num_points;
  }
  VisibilityFixture(const VisibilityFixture&) = delete;
  VisibilityFixture& operator=(const VisibilityFixture&) = delete;
};

// A step-2 match of query descriptor `query` to point `point` at Hamming distance `h`.
inline Match MatchAt(uint32_t query, uint32_t point, uint32_t h) {
  Match m;
  m.query_index = query;
  m.point_id = point;
  m.hamming_distance = h;
  return m;
}

// A signature whose lowest `h` bits are set: its distance to 0 is h.
inline uint64_t LowBits(uint32_t h) { return h >= 64 ? ~0ull : ((1ull << h) - 1); }

}  // namespace cpfloc::testing
