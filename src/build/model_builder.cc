#include "build/model_builder.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <optional>
#include <unordered_map>

#include "build/map_observations.h"
#include "build/reused_vocabulary.h"
#include "colmap/database.h"
#include "colmap/reconstruction_io.h"
#include "index/hamming_embedding.h"
#include "index/quantizer.h"
#include "index/vocabulary_training.h"
#include "model/model_writer.h"
#include "util/descriptor.h"
#include "util/progress.h"
#include "util/timer.h"

namespace cpfloc {
namespace {

constexpr int kDim = kDescriptorDim;

std::string AbsolutePath(const std::string& path) {
  std::error_code ec;
  const auto absolute = std::filesystem::absolute(path, ec);
  return ec ? path : absolute.lexically_normal().string();
}

// Runs f(begin, end) over [0, count) split into `threads` contiguous chunks.
// Checks that the database holds every image of the reconstruction under the same id and name.
Status CheckDatabaseImages(const colmap::Reconstruction& reconstruction,
                           const colmap::FeatureDatabase& database, const std::string& sparse_dir) {
  CPFLOC_ASSIGN_OR_RETURN(const std::vector<colmap::DatabaseImage> db_images,
                          database.ReadImages());
  std::unordered_map<uint32_t, const colmap::DatabaseImage*> by_id;
  for (const auto& image : db_images) by_id[image.image_id] = &image;
  for (const auto& [image_id, image] : reconstruction.images) {
    const auto it = by_id.find(image_id);
    if (it == by_id.end()) {
      return InvalidArgumentError("image id " + std::to_string(image_id) + " ('" + image.name +
                                  "') of " + sparse_dir + " is not in database " +
                                  database.path() +
                                  " (the database must be the one the model was built from)");
    }
    if (it->second->name != image.name) {
      return InvalidArgumentError("image id " + std::to_string(image_id) + " is '" + image.name +
                                  "' in " + sparse_dir + " but '" + it->second->name +
                                  "' in database " + database.path());
    }
  }
  return Status::Ok();
}

}  // namespace

StatusOr<ModelContent> BuildModelContent(const BuildOptions& options, BuildReport* report) {
  CPFLOC_RETURN_IF_ERROR(options.Validate());
  BuildReport local_report;
  BuildReport& rep = report != nullptr ? *report : local_report;
  Timer total, step;

  // --- The reused vocabulary first: reading a large map takes minutes, and a bad
  // --vocabulary-from should fail before that, not after.
  std::optional<ReusedVocabulary> reused_vocabulary;
  if (!options.vocabulary_from.empty()) {
    spdlog::info("reading the vocabulary of {}", options.vocabulary_from);
    CPFLOC_ASSIGN_OR_RETURN(reused_vocabulary, LoadReusedVocabulary(options.vocabulary_from));
    rep.seconds_vocabulary = step.ElapsedSeconds();
    step.Restart();
  }

  // --- Reading.
  spdlog::info("reading COLMAP model {}", options.sparse_dir);
  CPFLOC_ASSIGN_OR_RETURN(colmap::Reconstruction reconstruction,
                          colmap::ReadReconstruction(options.sparse_dir, options.sparse_format));
  if (reconstruction.points3D.empty()) {
    return InvalidArgumentError("COLMAP model " + options.sparse_dir + " has no 3D points");
  }
  if (reconstruction.points3D.size() >= (1ull << 32) - 1) {
    return InvalidArgumentError("COLMAP model " + options.sparse_dir + " has " +
                                std::to_string(reconstruction.points3D.size()) +
                                " points; the limit is 4294967294");
  }
  CPFLOC_ASSIGN_OR_RETURN(auto database,
                          colmap::FeatureDatabase::OpenReadOnly(options.database_path));
  CPFLOC_RETURN_IF_ERROR(CheckDatabaseImages(reconstruction, *database, options.sparse_dir));

  ModelContent content;
  std::unordered_map<uint32_t, uint32_t> camera_index;
  for (const auto& [camera_id, camera] : reconstruction.cameras) {
    camera_index[camera_id] = static_cast<uint32_t>(content.cameras.size());
    ModelCameraInfo info;
    info.colmap_camera_id = camera_id;
    info.model_id = static_cast<int32_t>(camera.model);
    info.width = static_cast<uint32_t>(camera.width);
    info.height = static_cast<uint32_t>(camera.height);
    info.params = camera.params;
    content.cameras.push_back(std::move(info));
  }
  for (const auto& [image_id, image] : reconstruction.images) {
    const auto cam = camera_index.find(image.camera_id);
    if (cam == camera_index.end()) {
      return InvalidArgumentError("image id " + std::to_string(image_id) + " in " +
                                  options.sparse_dir + " names unknown camera id " +
                                  std::to_string(image.camera_id));
    }
    ModelImageInfo info;
    info.name = image.name;
    info.colmap_image_id = image_id;
    info.camera_index = cam->second;
    const auto& q = image.cam_from_world_rotation;
    info.cam_from_world_rotation = {q.w(), q.x(), q.y(), q.z()};
    for (int k = 0; k < 3; ++k) info.cam_from_world_translation[k] = image.cam_from_world_translation[k];
    content.images.push_back(std::move(info));
  }
  CPFLOC_ASSIGN_OR_RETURN(MapObservations obs,
                          GatherMapObservations(reconstruction, *database, options.sparse_dir));
  rep.seconds_reading = step.ElapsedSeconds();
  spdlog::info("read {} points, {} images, {} observations in {:.1f} s",
               reconstruction.points3D.size(), reconstruction.images.size(), obs.size(),
               rep.seconds_reading);

  // --- Descriptor kind: RootSIFT is used as is, SIFT converted (METHOD.md "descriptors").
  rep.descriptor_kind = ConvertToRootSift(options.descriptor_input, &obs);
  spdlog::info("descriptors: {}", rep.descriptor_kind);

  // --- Vocabulary: trained on this map, or reused from another model.
  step.Restart();
  std::vector<float> reused_projection;
  uint64_t projection_seed = options.projection_seed;
  if (reused_vocabulary.has_value()) {
    reused_vocabulary->MoveVocabularyInto(content);
    if (reused_vocabulary->signature_bits == options.signature_bits) {
      reused_projection = std::move(reused_vocabulary->projection);
      projection_seed = reused_vocabulary->projection_seed;
    }
    reused_vocabulary.reset();
    rep.vocabulary_source = "reused from " + AbsolutePath(options.vocabulary_from);
  } else {
    VocabularyTrainingOptions vocabulary_options;
    vocabulary_options.num_words = ChooseNumWords(options, obs.size());
    vocabulary_options.iterations = options.kmeans_iterations;
    vocabulary_options.seed = options.seed;
    vocabulary_options.max_training_descriptors = options.max_training_descriptors;
    vocabulary_options.num_threads = options.num_threads;
    spdlog::info("training a {}-word vocabulary on {} descriptors", vocabulary_options.num_words,
                 std::min(obs.size(), options.max_training_descriptors));
    CPFLOC_ASSIGN_OR_RETURN(TrainedVocabulary vocabulary,
                            TrainVocabulary(obs.descriptors, obs.size(), vocabulary_options));
    rep.vocabulary_source = "trained: " + std::to_string(vocabulary.num_words) + " words (asked " +
                            std::to_string(vocabulary_options.num_words) + ") on " +
                            std::to_string(std::min(obs.size(), options.max_training_descriptors)) +
                            " descriptors";
    vocabulary.MoveInto(content);
  }
  rep.seconds_vocabulary += step.ElapsedSeconds();

  // --- Assignment of every observation to its word.
  step.Restart();
  const VocabularyView vocabulary_view{content.num_coarse(), content.num_words,
                                       content.coarse_centroids, content.coarse_word_offsets,
                                       content.word_centroids};
  QuantizerOptions quantizer_options;
  quantizer_options.coarse_probes = static_cast<uint32_t>(options.build_coarse_probes);
  CPFLOC_ASSIGN_OR_RETURN(const Quantizer quantizer,
                          Quantizer::Create(vocabulary_view, quantizer_options));
  CPFLOC_ASSIGN_OR_RETURN(const std::vector<uint32_t> word_of_observation,
                          AssignObservationsToWords(quantizer, obs, options.num_threads));
  PointWordEntries entries = MakePointWordEntries(obs, word_of_observation, content.num_words);
  rep.seconds_assignment = step.ElapsedSeconds();

  // --- Hamming embedding of the per-(point, word) integer means.
  step.Restart();
  content.signature_bits = options.signature_bits;
  content.projection_seed = projection_seed;
  if (!reused_projection.empty()) {
    content.projection = std::move(reused_projection);
  } else {
    CPFLOC_ASSIGN_OR_RETURN(content.projection, MakeRandomOrthogonalProjection(
                                                    options.signature_bits, projection_seed));
  }
  const size_t num_entries = entries.point_ids.size();
  spdlog::info("hamming embedding: per-word median thresholds over {} entries", num_entries);
  CPFLOC_ASSIGN_OR_RETURN(content.thresholds,
                          ComputeMedianThresholds(content.projection, content.signature_bits,
                                                  content.num_words, entries.words,
                                                  entries.mean_descriptors, num_entries));
  const HammingEmbeddingView embedding_view{content.signature_bits, content.signature_bits / 64,
                                            content.projection, content.thresholds};
  // The portable kernel: the thresholds above are medians of exactly these projections, so a
  // word's median entry gets bit 0 (not above its own threshold) and the model does not depend
  // on the CPU that built it. FMA rounding would flip those ties.
  CPFLOC_ASSIGN_OR_RETURN(const HammingEmbedder embedder,
                          HammingEmbedder::Create(embedding_view, /*allow_simd=*/false));
  const size_t signature_words = embedder.words_per_signature();
  content.entry_signatures.resize(num_entries * signature_words);
  {
    Progress progress("hamming embedding: signatures", num_entries);
    constexpr size_t kChunk = 1 << 16;
    for (size_t b = 0; b < num_entries; b += kChunk) {
      const size_t count = std::min(kChunk, num_entries - b);
      CPFLOC_RETURN_IF_ERROR(embedder.ComputeSignatures(
          std::span<const uint32_t>(entries.words.data() + b, count),
          std::span<const uint8_t>(entries.mean_descriptors.data() + b * kDim, count * kDim), count,
          std::span<uint64_t>(content.entry_signatures.data() + b * signature_words,
                              count * signature_words)));
      progress.Advance(count);
    }
  }
  content.word_entry_offsets = std::move(entries.word_offsets);
  content.entry_point_ids = std::move(entries.point_ids);
  rep.seconds_embedding = step.ElapsedSeconds();

  // --- Points (double origin + float offsets) and the visibility graph.
  const uint32_t num_points = static_cast<uint32_t>(reconstruction.points3D.size());
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();
  for (const auto& [id, p] : reconstruction.points3D) origin += p.xyz;
  origin /= num_points;
  content.origin = {origin.x(), origin.y(), origin.z()};
  content.point_offsets_xyz.reserve(3ull * num_points);
  content.point_colmap_ids.reserve(num_points);
  for (const auto& [id, p] : reconstruction.points3D) {
    for (int k = 0; k < 3; ++k) content.point_offsets_xyz.push_back(static_cast<float>(p.xyz[k] - origin[k]));
    content.point_colmap_ids.push_back(id);
  }
  // Observations are ordered by point; an image is listed once per point.
  content.point_image_offsets.assign(num_points + 1, 0);
  for (size_t i = 0; i < obs.size();) {
    const uint32_t point = obs.point_index[i];
    size_t j = i;
    while (j < obs.size() && obs.point_index[j] == point) ++j;
    std::vector<uint32_t> images(obs.image_index.begin() + i, obs.image_index.begin() + j);
    std::sort(images.begin(), images.end());
    images.erase(std::unique(images.begin(), images.end()), images.end());
    for (uint32_t image : images) {
      content.point_image_ids.push_back(image);
      ++content.images[image].num_points_seen;
    }
    content.point_image_offsets[point + 1] = static_cast<uint32_t>(content.point_image_ids.size());
    i = j;
  }

  rep.num_points = num_points;
  rep.num_images = static_cast<uint32_t>(content.images.size());
  rep.num_observations = content.point_image_ids.size();
  rep.num_entries = content.entry_point_ids.size();
  rep.num_words = content.num_words;

  nlohmann::json metadata;
  metadata["tool"] = "cpfloc build";
  metadata["tool_version"] = CPFLOC_VERSION_STRING;
  metadata["source"] = {{"sparse_dir", AbsolutePath(options.sparse_dir)},
                        {"database", AbsolutePath(options.database_path)}};
  metadata["options"] = {{"num_words_requested", options.num_words},
                         {"descriptors_per_word", options.descriptors_per_word},
                         {"max_words", options.max_words},
                         {"min_words", options.min_words},
                         {"max_training_descriptors", options.max_training_descriptors},
                         {"kmeans_iterations", options.kmeans_iterations},
                         {"build_coarse_probes", options.build_coarse_probes},
                         {"vocabulary_from", options.vocabulary_from},
                         {"signature_bits", options.signature_bits},
                         {"projection_seed", projection_seed},
                         {"seed", options.seed}};
  metadata["counts"] = {{"points", rep.num_points},         {"images", rep.num_images},
                        {"observations", rep.num_observations}, {"entries", rep.num_entries},
                        {"words", rep.num_words},           {"cameras", content.cameras.size()}};
  metadata["num_words"] = rep.num_words;
  metadata["descriptors"] = rep.descriptor_kind;
  metadata["vocabulary"] = rep.vocabulary_source;
  content.metadata_json = metadata.dump();
  rep.seconds_total = total.ElapsedSeconds();
  return content;
}

StatusOr<BuildReport> BuildModel(const BuildOptions& options) {
  BuildReport report;
  Timer total;
  CPFLOC_ASSIGN_OR_RETURN(const ModelContent content, BuildModelContent(options, &report));
  Timer writing;
  CPFLOC_RETURN_IF_ERROR(WriteModel(content, options.out_path));
  report.seconds_writing = writing.ElapsedSeconds();
  report.seconds_total = total.ElapsedSeconds();
  return report;
}

}  // namespace cpfloc
