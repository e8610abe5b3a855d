#include "build/build_fixtures.h"

#include <gtest/gtest.h>
#include <sys/wait.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <random>
#include <set>
#include <sstream>

#include "colmap/reconstruction_io.h"
#include "index/hamming_embedding.h"
#include "index/quantizer.h"
#include "model/model.h"
#include "util/descriptor.h"
#include "test_support/model_content_matchers.h"

#ifndef CPFLOC_BINARY
#error "CPFLOC_BINARY (path of the cpfloc executable) must be defined by the build"
#endif

namespace cpfloc::build_testing {
namespace {

constexpr int kDim = kDescriptorDim;

// A SIFT-like histogram: non-negative, peaky (u^4 of uniform u), so that its RootSIFT and
// its L2 SIFT forms fall on either side of the detector's L1/L2 threshold as real ones do.
std::vector<float> RandomHistogram(std::mt19937_64& rng) {
  std::uniform_real_distribution<float> uniform(0.0f, 1.0f);
  std::vector<float> h(kDim);
  for (float& v : h) {
    const float u = uniform(rng);
    v = u * u * u * u;
  }
  return h;
}

std::vector<float> Perturb(const std::vector<float>& h, std::mt19937_64& rng, float noise) {
  std::normal_distribution<float> gaussian(0.0f, noise);
  std::vector<float> out(h.size());
  for (size_t i = 0; i < h.size(); ++i) out[i] = std::max(0.0f, h[i] * (1.0f + gaussian(rng)));
  return out;
}

void AppendRootSift(const std::vector<float>& histogram, std::vector<uint8_t>& out) {
  uint8_t root[kDim];
  SiftToRootSift(histogram.data(), root);
  out.insert(out.end(), root, root + kDim);
}

}  // namespace

Scene MakeScene(const SceneOptions& options) {
  std::mt19937_64 rng(options.seed);
  std::uniform_real_distribution<double> coordinate(-40.0, 40.0);
  Scene scene;
  colmap::Reconstruction& r = scene.reconstruction;
  r.cameras[3] = colmap::Camera{
      3, colmap::CameraModelId::kSimpleRadial, 640, 480, {500.0, 320.0, 240.0, 0.01}};
  std::vector<uint32_t> image_ids;
  for (uint32_t i = 0; i < options.num_images; ++i) {
    colmap::Image image;
    image.image_id = 1 + 2 * i;
    char name[32];
    std::snprintf(name, sizeof(name), "seq/img_%03u.jpg", i);
    image.name = name;
    image.camera_id = 3;
    image.cam_from_world_rotation =
        Eigen::Quaterniond(Eigen::AngleAxisd(0.1 * i, Eigen::Vector3d(0.2, 1.0, 0.1).normalized()));
    image.cam_from_world_translation = Eigen::Vector3d(0.5 * i, -1.0, 3.0);
    image_ids.push_back(image.image_id);
    r.images[image.image_id] = std::move(image);
    scene.descriptors[image_ids.back()];
  }
  std::uniform_int_distribution<uint32_t> track_length(2,
                                                       std::min<uint32_t>(4, options.num_images));
  std::uniform_real_distribution<double> chance(0.0, 1.0);
  for (uint32_t p = 0; p < options.num_points; ++p) {
    colmap::Point3D point;
    point.point3D_id = 10 + 3 * p;
    for (int k = 0; k < 3; ++k) point.xyz[k] = options.coordinate_offset[k] + coordinate(rng);
    point.error = 0.5;
    const std::vector<float> prototype = RandomHistogram(rng);
    std::vector<uint32_t> chosen = image_ids;
    std::shuffle(chosen.begin(), chosen.end(), rng);
    chosen.resize(track_length(rng));
    // Now and then a point is seen twice by one image (COLMAP allows it; the visibility graph
    // must count the image once).
    if (chance(rng) < 0.1) chosen.push_back(chosen.front());
    for (uint32_t image_id : chosen) {
      colmap::Image& image = r.images[image_id];
      const uint32_t index = static_cast<uint32_t>(image.points2D.size());
      colmap::Point2D point2d;
      point2d.xy = Eigen::Vector2d(10.0 + index, 20.0 + 0.5 * index);
      point2d.point3D_id = static_cast<int64_t>(point.point3D_id);
      image.points2D.push_back(point2d);
      AppendRootSift(Perturb(prototype, rng, 0.15f), scene.descriptors[image_id]);
      point.track.push_back({image_id, index});
    }
    r.points3D[point.point3D_id] = std::move(point);
  }
  for (uint32_t image_id : image_ids) {
    colmap::Image& image = r.images[image_id];
    for (uint32_t k = 0; k < options.untriangulated_per_image; ++k) {
      colmap::Point2D point2d;
      point2d.xy = Eigen::Vector2d(300.0 + k, 400.0 - k);
      image.points2D.push_back(point2d);
      AppendRootSift(RandomHistogram(rng), scene.descriptors[image_id]);
    }
  }
  return scene;
}

std::vector<uint8_t> RootSiftToL2Sift(const std::vector<uint8_t>& root_sift) {
  std::vector<uint8_t> sift(root_sift.size());
  for (size_t d = 0; d + kDim <= root_sift.size(); d += kDim) {
    double squares[kDim];
    double l2 = 0.0;
    for (int i = 0; i < kDim; ++i) {
      squares[i] = static_cast<double>(root_sift[d + i]) * root_sift[d + i];
      l2 += squares[i] * squares[i];
    }
    l2 = std::sqrt(l2);
    for (int i = 0; i < kDim; ++i) {
      const double v = l2 > 0.0 ? std::round(512.0 * squares[i] / l2) : 0.0;
      sift[d + i] = static_cast<uint8_t>(std::min(255.0, v));
    }
  }
  return sift;
}

void WriteDatabase(const colmap::Reconstruction& reconstruction,
                   const std::map<uint32_t, std::vector<uint8_t>>& descriptors,
                   const std::string& path) {
  auto created = colmap::FeatureDatabase::Create(path);
  ASSERT_TRUE(created.ok()) << created.status().ToString();
  colmap::FeatureDatabase& db = **created;
  ASSERT_TRUE(db.BeginTransaction().ok());
  for (const auto& [id, camera] : reconstruction.cameras) {
    ASSERT_TRUE(db.WriteCamera(camera).ok());
  }
  for (const auto& [id, image] : reconstruction.images) {
    const Status written = db.WriteImage({id, image.name, image.camera_id});
    ASSERT_TRUE(written.ok()) << written.ToString();
    colmap::Keypoints keypoints;
    keypoints.num_keypoints = static_cast<uint32_t>(image.points2D.size());
    keypoints.cols = 2;
    for (const auto& p : image.points2D) {
      keypoints.data.push_back(static_cast<float>(p.xy.x()));
      keypoints.data.push_back(static_cast<float>(p.xy.y()));
    }
    ASSERT_TRUE(db.WriteKeypoints(id, keypoints).ok());
    const auto it = descriptors.find(id);
    if (it == descriptors.end()) continue;  // a test leaving an image without descriptors
    colmap::Descriptors d;
    d.num_descriptors = static_cast<uint32_t>(it->second.size() / kDim);
    d.data = it->second;
    const Status s = db.WriteDescriptors(id, d);
    ASSERT_TRUE(s.ok()) << s.ToString();
  }
  ASSERT_TRUE(db.CommitTransaction().ok());
}

WrittenScene WriteScene(const Scene& scene, const std::string& dir, SparseFormat format,
                        const std::map<uint32_t, std::vector<uint8_t>>* descriptors) {
  WrittenScene written{dir + "/sparse", dir + "/database.db"};
  const Status s =
      format == SparseFormat::kText
          ? colmap::WriteReconstructionText(scene.reconstruction, written.sparse_dir)
          : colmap::WriteReconstructionBinary(scene.reconstruction, written.sparse_dir);
  EXPECT_TRUE(s.ok()) << s.ToString();
  WriteDatabase(scene.reconstruction, descriptors != nullptr ? *descriptors : scene.descriptors,
                written.database_path);
  return written;
}

std::map<uint32_t, std::vector<uint8_t>> ReadAllDescriptors(const colmap::FeatureDatabase& db,
                                                            const colmap::Reconstruction& r) {
  std::map<uint32_t, std::vector<uint8_t>> out;
  for (const auto& [id, image] : r.images) {
    auto d = db.ReadDescriptors(id);
    EXPECT_TRUE(d.ok()) << d.status().ToString();
    if (d.ok()) out[id] = std::move(d->data);
  }
  return out;
}

uint64_t ExpectContentMatchesInputs(const ModelContent& content,
                                    const colmap::Reconstruction& reconstruction,
                                    const std::map<uint32_t, std::vector<uint8_t>>& descriptors,
                                    uint32_t coarse_probes) {
  // --- Images and cameras, in id order.
  EXPECT_EQ(content.cameras.size(), reconstruction.cameras.size());
  EXPECT_EQ(content.images.size(), reconstruction.images.size());
  if (content.images.size() != reconstruction.images.size()) return 0;
  std::map<uint32_t, uint32_t> image_index;
  for (const auto& [id, image] : reconstruction.images) {
    const uint32_t index = static_cast<uint32_t>(image_index.size());
    image_index[id] = index;
    const ModelImageInfo& info = content.images[index];
    EXPECT_EQ(info.colmap_image_id, id);
    EXPECT_EQ(info.name, image.name);
    EXPECT_LT(info.camera_index, content.cameras.size());
    if (info.camera_index < content.cameras.size()) {
      const ModelCameraInfo& camera = content.cameras[info.camera_index];
      const colmap::Camera& expected = reconstruction.cameras.at(image.camera_id);
      EXPECT_EQ(camera.colmap_camera_id, image.camera_id);
      EXPECT_EQ(camera.model_id, static_cast<int32_t>(expected.model));
      EXPECT_EQ(camera.width, expected.width);
      EXPECT_EQ(camera.height, expected.height);
      EXPECT_EQ(camera.params, expected.params);
    }
    EXPECT_EQ(info.cam_from_world_rotation[0], image.cam_from_world_rotation.w());
    EXPECT_EQ(info.cam_from_world_rotation[1], image.cam_from_world_rotation.x());
    EXPECT_EQ(info.cam_from_world_translation[2], image.cam_from_world_translation.z());
  }

  // --- Points, in id order: position = origin + float offset, within float precision.
  const size_t num_points = reconstruction.points3D.size();
  EXPECT_EQ(content.num_points(), num_points);
  EXPECT_EQ(content.point_colmap_ids.size(), num_points);
  EXPECT_EQ(content.point_image_offsets.size(), num_points + 1);
  if (content.num_points() != num_points || content.point_colmap_ids.size() != num_points ||
      content.point_image_offsets.size() != num_points + 1) {
    return 0;
  }
  std::vector<uint32_t> expected_seen(content.images.size(), 0);
  uint32_t point = 0;
  for (const auto& [id, p] : reconstruction.points3D) {
    EXPECT_EQ(content.point_colmap_ids[point], id);
    for (int k = 0; k < 3; ++k) {
      const double offset = content.point_offsets_xyz[3 * point + k];
      const double position = content.origin[k] + offset;
      // One float rounding of the offset: relative error 2^-24 of it.
      const double tolerance = std::abs(p.xyz[k] - content.origin[k]) * 0x1p-23 + 1e-12;
      EXPECT_NEAR(position, p.xyz[k], tolerance) << "point3D " << id << " coordinate " << k;
    }
    std::set<uint32_t> images;
    for (const auto& element : p.track) images.insert(image_index.at(element.image_id));
    std::vector<uint32_t> stored(
        content.point_image_ids.begin() + content.point_image_offsets[point],
        content.point_image_ids.begin() + content.point_image_offsets[point + 1]);
    std::sort(stored.begin(), stored.end());
    EXPECT_EQ(stored, std::vector<uint32_t>(images.begin(), images.end())) << "point3D " << id;
    for (uint32_t image : images) ++expected_seen[image];
    ++point;
  }
  for (size_t i = 0; i < content.images.size(); ++i) {
    EXPECT_EQ(content.images[i].num_points_seen, expected_seen[i]) << content.images[i].name;
  }

  // --- Entries: one per (point, word), mean of the observations the quantizer puts in that word.
  const VocabularyView vocabulary{.num_coarse = content.num_coarse(),
                                  .num_words = content.num_words,
                                  .coarse_centroids = content.coarse_centroids,
                                  .coarse_word_offsets = content.coarse_word_offsets,
                                  .word_centroids = content.word_centroids};
  QuantizerOptions quantizer_options;
  quantizer_options.coarse_probes = coarse_probes;
  auto quantizer = Quantizer::Create(vocabulary, quantizer_options);
  EXPECT_TRUE(quantizer.ok()) << quantizer.status().ToString();
  if (!quantizer.ok()) return 0;
  std::map<std::pair<uint32_t, uint32_t>, std::vector<uint32_t>>
      sums;  // (word, point) -> 128 sums + n
  point = 0;
  for (const auto& [id, p] : reconstruction.points3D) {
    for (const auto& element : p.track) {
      const uint8_t* d =
          descriptors.at(element.image_id).data() + static_cast<size_t>(element.point2D_idx) * kDim;
      auto& s = sums[{quantizer->Assign(d), point}];
      s.resize(kDim + 1, 0);
      for (int k = 0; k < kDim; ++k) s[k] += d[k];
      ++s[kDim];
    }
    ++point;
  }
  EXPECT_EQ(content.num_entries(), sums.size());
  EXPECT_EQ(content.word_entry_offsets.size(), content.num_words + 1ull);
  if (content.word_entry_offsets.size() != content.num_words + 1ull) return 0;
  const uint32_t words_per_signature = content.signature_bits / 64;
  const HammingEmbeddingView embedding{content.signature_bits, words_per_signature,
                                       content.projection, content.thresholds};
  std::vector<std::vector<std::vector<float>>> projections_by_word(content.num_words);
  uint64_t checked = 0, signature_mismatches = 0, tie_bit_mismatches = 0, other_bit_mismatches = 0;
  for (uint32_t w = 0; w < content.num_words; ++w) {
    for (uint32_t e = content.word_entry_offsets[w]; e < content.word_entry_offsets[w + 1]; ++e) {
      const uint32_t entry_point = content.entry_point_ids[e];
      const auto it = sums.find({w, entry_point});
      if (it == sums.end()) {
        ADD_FAILURE() << "entry " << e << " (word " << w << ", point " << entry_point
                      << ") has no observation assigned to that word";
        continue;
      }
      uint8_t mean[kDim];
      const uint32_t n = it->second[kDim];
      for (int k = 0; k < kDim; ++k) {
        mean[k] = static_cast<uint8_t>(std::lround(static_cast<double>(it->second[k]) / n));
      }
      uint64_t signature[2] = {0, 0};
      ComputeSignature(embedding, w, mean, signature);
      std::vector<float> projected(content.signature_bits);
      ProjectDescriptor(content.projection, content.signature_bits, mean, projected.data());
      const float* threshold =
          content.thresholds.data() + static_cast<size_t>(w) * content.signature_bits;
      bool entry_differs = false;
      for (uint32_t bit = 0; bit < content.signature_bits; ++bit) {
        const uint64_t stored =
            content.entry_signatures[static_cast<size_t>(e) * words_per_signature + bit / 64];
        if (((stored ^ signature[bit / 64]) >> (bit % 64) & 1) == 0) continue;
        entry_differs = true;
        // A bit whose projection equals the threshold (the median entry of an odd-sized word)
        // is 0 by definition (bit = projection > threshold); it flips when the signature is
        // computed with other float arithmetic (FMA) than the threshold was.
        if (projected[bit] == threshold[bit])
          ++tie_bit_mismatches;
        else
          ++other_bit_mismatches;
      }
      if (entry_differs && ++signature_mismatches <= 3) {
        ADD_FAILURE() << "entry " << e << " (word " << w << ", point " << entry_point << ", " << n
                      << " observations): stored signature " << std::hex
                      << content.entry_signatures[static_cast<size_t>(e) * words_per_signature]
                      << ", ComputeSignature of the mean " << signature[0] << std::dec;
      }
      projections_by_word[w].push_back(std::move(projected));
      ++checked;
    }
  }
  EXPECT_EQ(signature_mismatches, 0u)
      << "entries whose stored signature differs from ComputeSignature, of " << checked;
  EXPECT_EQ(other_bit_mismatches, 0u) << "differing bits away from the threshold";
  EXPECT_EQ(tie_bit_mismatches, 0u)
      << "differing bits whose projection equals the threshold (median entries): the builder's "
         "signatures use different float arithmetic than its thresholds";

  // --- Thresholds: per word and bit a median of that word's entries (all entries for a word
  // without any): at most half of the values on either side.
  std::vector<std::vector<float>> all;
  for (const auto& list : projections_by_word) all.insert(all.end(), list.begin(), list.end());
  uint64_t bad_thresholds = 0;
  for (uint32_t w = 0; w < content.num_words; ++w) {
    const auto& values = projections_by_word[w].empty() ? all : projections_by_word[w];
    for (uint32_t b = 0; b < content.signature_bits; ++b) {
      const float t = content.thresholds[static_cast<size_t>(w) * content.signature_bits + b];
      size_t above = 0, below = 0;
      for (const auto& v : values) {
        above += v[b] > t;
        below += v[b] < t;
      }
      if (2 * above > values.size() || 2 * below > values.size()) {
        if (++bad_thresholds <= 5) {
          ADD_FAILURE() << "word " << w << " bit " << b << ": threshold " << t << " has " << above
                        << " values above and " << below << " below of " << values.size();
        }
      }
    }
  }
  EXPECT_EQ(bad_thresholds, 0u);
  return checked;
}

ModelContent ReadModelFile(const std::string& path) {
  auto model = Model::Open(path);
  EXPECT_TRUE(model.ok()) << model.status().ToString();
  if (!model.ok()) return {};
  auto content = ReadModelContent(**model);
  EXPECT_TRUE(content.ok()) << content.status().ToString();
  return content.ok() ? std::move(*content) : ModelContent{};
}

void ExpectSameArrays(const ModelContent& a, const ModelContent& b) {
  testing::ExpectModelArraysEqual(a, b);
}

std::string Quote(const std::string& text) {
  std::string out = "'";
  for (char c : text) {
    if (c == '\'')
      out += "'\\''";
    else
      out += c;
  }
  return out + "'";
}

CommandResult RunCpfloc(const std::string& arguments) {
  const std::string command = Quote(CPFLOC_BINARY) + " " + arguments + " 2>&1";
  CommandResult result;
  FILE* pipe = popen(command.c_str(), "r");
  if (pipe == nullptr) {
    ADD_FAILURE() << "cannot run " << command;
    return result;
  }
  char buffer[4096];
  size_t n;
  while ((n = std::fread(buffer, 1, sizeof(buffer), pipe)) > 0) result.output.append(buffer, n);
  const int status = pclose(pipe);
  if (status != -1 && WIFEXITED(status)) result.exit_code = WEXITSTATUS(status);
  return result;
}

std::vector<std::string> ListDirectory(const std::string& dir) {
  std::vector<std::string> names;
  std::error_code ec;
  for (const auto& entry : std::filesystem::directory_iterator(dir, ec)) {
    names.push_back(entry.path().filename().string());
  }
  std::sort(names.begin(), names.end());
  return names;
}

std::string ReadFileBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream out;
  out << in.rdbuf();
  return out.str();
}

}  // namespace cpfloc::build_testing
