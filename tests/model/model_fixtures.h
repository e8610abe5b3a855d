// Small random ModelContent fixtures for the model tests.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "model/model_content.h"

namespace cpfloc::testing {

struct FixtureOptions {
  uint32_t signature_bits = 64;
  uint32_t num_coarse = 4;
  uint32_t num_words = 24;
  uint32_t num_points = 60;
  uint32_t num_images = 12;  // > 65,535 makes the file store uint32 image ids
  uint32_t num_cameras = 3;
  bool large_colmap_ids = false;  // point COLMAP ids above 2^32 (stored as uint64)
  uint64_t seed = 1;
  bool integer_centroids = false;  // centroids that are all bytes (stored as u8 since v3)
};

// A consistent content: every point has 1-3 words and sees 1-4 distinct images.
ModelContent MakeFixtureContent(const FixtureOptions& options = {});

// Whole file as bytes, and back.
std::vector<char> ReadFileBytes(const std::string& path);
void WriteFileBytes(const std::string& path, const std::vector<char>& bytes);

}  // namespace cpfloc::testing
