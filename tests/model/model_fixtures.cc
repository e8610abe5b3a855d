#include "model/model_fixtures.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <iterator>
#include <random>
#include <stdexcept>

namespace cpfloc::testing {

ModelContent MakeFixtureContent(const FixtureOptions& options) {
  std::mt19937_64 rng(options.seed);
  std::uniform_real_distribution<float> unit(-1.0f, 1.0f);
  ModelContent content;
  constexpr int kDim = ModelContent::kDescriptorDim;

  content.num_words = options.num_words;
  content.coarse_centroids.resize(size_t{options.num_coarse} * kDim);
  for (float& v : content.coarse_centroids) v = unit(rng);
  // Words spread over the coarse cells; some cells may get none.
  content.coarse_word_offsets.assign(options.num_coarse + 1, 0);
  for (uint32_t c = 1; c < options.num_coarse; ++c) {
    content.coarse_word_offsets[c] =
        std::min<uint32_t>(options.num_words, c * options.num_words / options.num_coarse + (c % 2));
  }
  content.coarse_word_offsets.back() = options.num_words;
  content.word_centroids.resize(size_t{options.num_words} * kDim);
  for (float& v : content.word_centroids) v = unit(rng);
  if (options.integer_centroids) {
    for (std::vector<float>* centroids : {&content.coarse_centroids, &content.word_centroids}) {
      for (float& v : *centroids) v = std::nearbyint((v + 1.0f) * 127.5f);
    }
  }

  content.signature_bits = options.signature_bits;
  content.projection_seed = options.seed * 7919;
  content.projection.resize(size_t{options.signature_bits} * kDim);
  for (float& v : content.projection) v = unit(rng);
  content.thresholds.resize(size_t{options.num_words} * options.signature_bits);
  for (float& v : content.thresholds) v = unit(rng);

  // (point, word) pairs grouped by word.
  std::vector<std::vector<uint32_t>> points_of_word(options.num_words);
  for (uint32_t p = 0; p < options.num_points; ++p) {
    const int num = 1 + static_cast<int>(rng() % 3);
    for (int k = 0; k < num; ++k) points_of_word[rng() % options.num_words].push_back(p);
  }
  const uint32_t words_per_signature = options.signature_bits / 64;
  content.word_entry_offsets.push_back(0);
  for (const auto& points : points_of_word) {
    for (const uint32_t p : points) {
      content.entry_point_ids.push_back(p);
      for (uint32_t w = 0; w < words_per_signature; ++w) content.entry_signatures.push_back(rng());
    }
    content.word_entry_offsets.push_back(static_cast<uint32_t>(content.entry_point_ids.size()));
  }

  content.origin = {1234567.25, -7654321.5, 42.125};
  content.point_offsets_xyz.resize(size_t{options.num_points} * 3);
  for (float& v : content.point_offsets_xyz) v = 100.0f * unit(rng);
  for (uint32_t p = 0; p < options.num_points; ++p) {
    content.point_colmap_ids.push_back(options.large_colmap_ids ? (uint64_t{1} << 40) + 3 * p
                                                                : 1000 + 3 * p);
  }

  std::vector<uint32_t> num_points_seen(options.num_images, 0);
  content.point_image_offsets.push_back(0);
  for (uint32_t p = 0; p < options.num_points; ++p) {
    const uint32_t num = std::min<uint32_t>(options.num_images, 1 + rng() % 4);
    std::vector<uint32_t> images;
    while (images.size() < num) {
      // Spread over the whole id range so uint32 fixtures use ids above 65,535.
      const auto image = static_cast<uint32_t>(rng() % options.num_images);
      if (std::find(images.begin(), images.end(), image) == images.end()) images.push_back(image);
    }
    for (const uint32_t image : images) {
      content.point_image_ids.push_back(image);
      ++num_points_seen[image];
    }
    content.point_image_offsets.push_back(static_cast<uint32_t>(content.point_image_ids.size()));
  }

  for (uint32_t c = 0; c < options.num_cameras; ++c) {
    ModelCameraInfo camera;
    camera.colmap_camera_id = 10 + c;
    camera.model_id = c % 2 == 0 ? 2 : 4;  // SIMPLE_RADIAL (4 params), OPENCV (8)
    camera.width = 1600 + c;
    camera.height = 1200 - c;
    camera.params.resize(camera.model_id == 2 ? 4 : 8);
    for (double& v : camera.params) v = 1000.0 * unit(rng);
    content.cameras.push_back(camera);
  }
  for (uint32_t i = 0; i < options.num_images; ++i) {
    ModelImageInfo image;
    image.name = "seq" + std::to_string(i % 3) + "/img_" + std::to_string(i) + ".jpg";
    image.colmap_image_id = 5 + 2 * i;
    image.camera_index = i % options.num_cameras;
    image.num_points_seen = num_points_seen[i] + 1;  // |P^d| may count points not stored here
    image.cam_from_world_rotation = {0.5, 0.5, -0.5, 0.5};
    image.cam_from_world_translation = {unit(rng) * 10.0, unit(rng) * 10.0, i * 0.5};
    content.images.push_back(image);
  }
  content.metadata_json =
      R"({"tool":"model_tests","seed":)" + std::to_string(options.seed) + R"(,"name":"Dubrovnik ÄÖ"})";
  return content;
}

std::vector<char> ReadFileBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error("cannot read " + path);
  return std::vector<char>(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

void WriteFileBytes(const std::string& path, const std::vector<char>& bytes) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  if (!out) throw std::runtime_error("cannot write " + path);
}

}  // namespace cpfloc::testing
