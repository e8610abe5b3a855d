#include "build/model_builder.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <optional>
#include <unordered_map>

#include "build/map_observations.h"
#include "build/reused_vocabulary.h"
#include "build/scene_placement.h"
#include "colmap/database.h"
#include "colmap/reconstruction_io.h"
#include "index/hamming_embedding.h"
#include "index/quantizer.h"
#include "index/vocabulary_training.h"
#include "model/array_checks.h"
#include "model/model_writer.h"
#include "util/descriptor.h"
#include "util/progress.h"
#include "util/timer.h"

namespace cpfloc {
namespace {

constexpr int kDim = kDescriptorDim;
// Float offsets from the origin round a point by up to half a float ulp per coordinate: 0.06 mm
// within 2 km of the origin, 0.5 mm at 8-16 km. Past this the build warns.
constexpr double kPositionErrorWarningM = 0.5e-3;

std::string AbsolutePath(const std::string& path) {
  std::error_code ec;
  const auto absolute = std::filesystem::absolute(path, ec);
  return ec ? path : absolute.lexically_normal().string();
}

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

// The map being assembled from its reconstructions, in --sparse order.
struct MapParts {
  MapObservations observations;
  std::vector<Eigen::Vector3d> positions;  // per point, translated into the map frame
  std::vector<uint64_t> point_ids;         // per point, renumbered
  Eigen::AlignedBox3d placed;              // union of the placed scenes' boxes
  uint64_t max_point_id = 0;
  uint32_t max_image_id = 0;
  uint32_t max_camera_id = 0;
};

// "id + offset" unless that passes `limit`.
Status CheckIdFits(uint64_t max_id, uint64_t offset, uint64_t limit, const char* what) {
  if (max_id > limit - offset) {
    return InvalidArgumentError(std::string(what) + " id " + std::to_string(max_id) +
                                " renumbered by +" + std::to_string(offset) + " exceeds " +
                                std::to_string(limit));
  }
  return Status::Ok();
}

// Reads one reconstruction and appends its cameras and images to `content` and its points and
// observations to `parts`, translated and renumbered after the ones before it.
Status AddReconstruction(const ReconstructionInput& input, const BuildOptions& options,
                         bool is_first, ModelContent* content, MapParts* parts,
                         BuildSourceReport* source) {
  spdlog::info("reading COLMAP model {}", input.sparse_dir);
  CPFLOC_ASSIGN_OR_RETURN(colmap::Reconstruction reconstruction,
                          colmap::ReadReconstruction(input.sparse_dir, options.sparse_format));
  if (reconstruction.points3D.empty()) {
    return InvalidArgumentError("COLMAP model " + input.sparse_dir + " has no 3D points");
  }
  constexpr uint64_t kMaxPoints = (1ull << 32) - 2;
  if (reconstruction.points3D.size() > kMaxPoints - parts->positions.size()) {
    return InvalidArgumentError("COLMAP model " + input.sparse_dir + " has " +
                                std::to_string(reconstruction.points3D.size()) + " points (" +
                                std::to_string(parts->positions.size()) +
                                " before it); the limit is 4294967294");
  }
  CPFLOC_ASSIGN_OR_RETURN(auto database, colmap::FeatureDatabase::OpenReadOnly(input.database_path));
  CPFLOC_RETURN_IF_ERROR(CheckDatabaseImages(reconstruction, *database, input.sparse_dir));

  source->sparse_dir = AbsolutePath(input.sparse_dir);
  source->database_path = AbsolutePath(input.database_path);
  source->num_points = static_cast<uint32_t>(reconstruction.points3D.size());
  source->num_images = static_cast<uint32_t>(reconstruction.images.size());
  source->num_cameras = static_cast<uint32_t>(reconstruction.cameras.size());
  source->first_point = static_cast<uint32_t>(parts->positions.size());
  source->first_image = static_cast<uint32_t>(content->images.size());
  source->first_camera = static_cast<uint32_t>(content->cameras.size());
  if (!is_first) {
    source->point_id_offset = parts->max_point_id;
    source->image_id_offset = parts->max_image_id;
    source->camera_id_offset = parts->max_camera_id;
  }

  // Ids: the first reconstruction keeps its own, every further one is shifted past the largest
  // id used so far, so ids stay unique and map back to the source by subtraction.
  uint32_t max_camera_id = 0, max_image_id = 0;
  uint64_t max_point_id = 0;
  for (const auto& [camera_id, camera] : reconstruction.cameras) max_camera_id = std::max(max_camera_id, camera_id);
  for (const auto& [image_id, image] : reconstruction.images) max_image_id = std::max(max_image_id, image_id);
  for (const auto& [point_id, point] : reconstruction.points3D) max_point_id = std::max(max_point_id, point_id);
  CPFLOC_RETURN_IF_ERROR(CheckIdFits(max_camera_id, source->camera_id_offset, UINT32_MAX, "camera"));
  CPFLOC_RETURN_IF_ERROR(CheckIdFits(max_image_id, source->image_id_offset, UINT32_MAX, "image"));
  CPFLOC_RETURN_IF_ERROR(CheckIdFits(max_point_id, source->point_id_offset, UINT64_MAX, "point3D"));

  // Placement: the scene's box holds its points and camera centres.
  Eigen::AlignedBox3d box;
  for (const auto& [id, p] : reconstruction.points3D) box.extend(p.xyz);
  for (const auto& [id, image] : reconstruction.images) {
    box.extend(-(image.cam_from_world_rotation.conjugate() * image.cam_from_world_translation));
  }
  const Eigen::Vector3d offset =
      is_first ? Eigen::Vector3d::Zero() : PlaceBeside(parts->placed, box, options.scene_gap_m);
  parts->placed.extend(box.translated(offset));
  source->offset = {offset.x(), offset.y(), offset.z()};

  std::unordered_map<uint32_t, uint32_t> camera_index;
  for (const auto& [camera_id, camera] : reconstruction.cameras) {
    camera_index[camera_id] = static_cast<uint32_t>(content->cameras.size());
    ModelCameraInfo info;
    info.colmap_camera_id = camera_id + source->camera_id_offset;
    info.model_id = static_cast<int32_t>(camera.model);
    info.width = static_cast<uint32_t>(camera.width);
    info.height = static_cast<uint32_t>(camera.height);
    info.params = camera.params;
    content->cameras.push_back(std::move(info));
  }
  for (const auto& [image_id, image] : reconstruction.images) {
    const auto cam = camera_index.find(image.camera_id);
    if (cam == camera_index.end()) {
      return InvalidArgumentError("image id " + std::to_string(image_id) + " in " +
                                  input.sparse_dir + " names unknown camera id " +
                                  std::to_string(image.camera_id));
    }
    ModelImageInfo info;
    info.name = image.name;
    info.colmap_image_id = image_id + source->image_id_offset;
    info.camera_index = cam->second;
    const auto& q = image.cam_from_world_rotation;
    info.cam_from_world_rotation = {q.w(), q.x(), q.y(), q.z()};
    // x_cam = R X + t = R (X + offset) + (t - R offset).
    const Eigen::Vector3d t = image.cam_from_world_translation - (q * offset);
    for (int k = 0; k < 3; ++k) info.cam_from_world_translation[k] = t[k];
    content->images.push_back(std::move(info));
  }
  parts->positions.reserve(parts->positions.size() + reconstruction.points3D.size());
  parts->point_ids.reserve(parts->point_ids.size() + reconstruction.points3D.size());
  for (const auto& [id, p] : reconstruction.points3D) {
    parts->positions.push_back(p.xyz + offset);
    parts->point_ids.push_back(id + source->point_id_offset);
  }
  parts->max_camera_id = std::max(parts->max_camera_id, max_camera_id + source->camera_id_offset);
  parts->max_image_id = std::max(parts->max_image_id, max_image_id + source->image_id_offset);
  parts->max_point_id = std::max(parts->max_point_id, max_point_id + source->point_id_offset);

  const size_t first_observation = parts->observations.size();
  CPFLOC_RETURN_IF_ERROR(AppendMapObservations(reconstruction, *database, input.sparse_dir,
                                               source->first_point, source->first_image,
                                               &parts->observations));
  source->num_observations = parts->observations.size() - first_observation;
  // RootSIFT is used as is, SIFT converted (METHOD.md "descriptors").
  source->descriptor_kind =
      ConvertToRootSift(options.descriptor_input, &parts->observations, first_observation);
  return Status::Ok();
}

}  // namespace

nlohmann::json SourceReportJson(const BuildSourceReport& source) {
  return {{"sparse_dir", source.sparse_dir},
          {"database", source.database_path},
          {"points", source.num_points},
          {"images", source.num_images},
          {"cameras", source.num_cameras},
          {"observations", source.num_observations},
          {"first_point", source.first_point},
          {"first_image", source.first_image},
          {"first_camera", source.first_camera},
          {"offset", source.offset},
          {"point_id_offset", source.point_id_offset},
          {"image_id_offset", source.image_id_offset},
          {"camera_id_offset", source.camera_id_offset},
          {"descriptors", source.descriptor_kind},
          {"max_position_error_m", source.max_position_error_m}};
}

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

  // --- Reading: every reconstruction, translated and renumbered into one map.
  ModelContent content;
  MapParts parts;
  const std::vector<ReconstructionInput> inputs = options.Reconstructions();
  rep.sources.assign(inputs.size(), BuildSourceReport{});
  for (size_t k = 0; k < inputs.size(); ++k) {
    const Status added =
        AddReconstruction(inputs[k], options, k == 0, &content, &parts, &rep.sources[k]);
    if (!added.ok() && inputs.size() == 1) return added;
    const std::string which = "reconstruction " + std::to_string(k + 1) + " of " +
                              std::to_string(inputs.size()) + " (--sparse " +
                              inputs[k].sparse_dir + " --database " + inputs[k].database_path + ")";
    if (!added.ok()) return added.WithContext(which);
    // One descriptor type per map: a detected mix means the databases were made differently.
    if (options.descriptor_input == DescriptorInput::kAuto &&
        rep.sources[k].descriptor_kind != rep.sources[0].descriptor_kind) {
      return InvalidArgumentError(
          which + ": its descriptors are " + rep.sources[k].descriptor_kind +
          " but those of reconstruction 1 (--database " + inputs[0].database_path + ") are " +
          rep.sources[0].descriptor_kind +
          "; a map needs one descriptor type (pass --descriptors sift|rootsift to force one)");
    }
    if (inputs.size() > 1) {
      const auto& o = rep.sources[k].offset;
      spdlog::info("{}: {} points, {} images, translated by ({:.1f}, {:.1f}, {:.1f})", which,
                   rep.sources[k].num_points, rep.sources[k].num_images, o[0], o[1], o[2]);
    }
  }
  MapObservations& obs = parts.observations;
  rep.descriptor_kind = rep.sources[0].descriptor_kind;
  rep.seconds_reading = step.ElapsedSeconds();
  spdlog::info("read {} points, {} images, {} observations in {:.1f} s", parts.positions.size(),
               content.images.size(), obs.size(), rep.seconds_reading);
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
    vocabulary_options.num_words =
        ChooseNumWords(options, obs.size(), parts.positions.size());
    vocabulary_options.iterations = options.kmeans_iterations;
    vocabulary_options.seed = options.seed;
    vocabulary_options.max_training_descriptors = options.max_training_descriptors;
    vocabulary_options.integer_centroids = options.integer_centroids;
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
  const VocabularyView vocabulary_view{.num_coarse = content.num_coarse(),
                                       .num_words = content.num_words,
                                       .coarse_centroids = content.coarse_centroids,
                                       .coarse_word_offsets = content.coarse_word_offsets,
                                       .word_centroids = content.word_centroids};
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
  const uint32_t num_points = static_cast<uint32_t>(parts.positions.size());
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3d& p : parts.positions) origin += p;
  origin /= num_points;
  content.origin = {origin.x(), origin.y(), origin.z()};
  content.point_offsets_xyz.reserve(3ull * num_points);
  for (const Eigen::Vector3d& p : parts.positions) {
    for (int k = 0; k < 3; ++k) content.point_offsets_xyz.push_back(static_cast<float>(p[k] - origin[k]));
  }
  content.point_colmap_ids = std::move(parts.point_ids);
  for (BuildSourceReport& source : rep.sources) {
    for (uint32_t i = source.first_point; i < source.first_point + source.num_points; ++i) {
      const float* stored = content.point_offsets_xyz.data() + 3ull * i;
      const Eigen::Vector3d position = origin + Eigen::Vector3d(stored[0], stored[1], stored[2]);
      source.max_position_error_m =
          std::max(source.max_position_error_m, (position - parts.positions[i]).norm());
    }
    if (source.max_position_error_m > kPositionErrorWarningM) {
      spdlog::warn(
          "points of {} are stored {:.2f} mm from their position (float offsets from the origin "
          "({:.1f}, {:.1f}, {:.1f})); lower --scene-gap or build it as a map of its own",
          source.sparse_dir, 1000 * source.max_position_error_m, origin.x(), origin.y(),
          origin.z());
    }
  }
  parts.positions = {};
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
  metadata["sources"] = nlohmann::json::array();
  for (const BuildSourceReport& source : rep.sources) metadata["sources"].push_back(SourceReportJson(source));
  metadata["options"] = {{"num_words_requested", options.num_words},
                         {"descriptors_per_word", options.descriptors_per_word},
                         {"max_words", options.max_words},
                         {"max_words_points", options.max_words_points},
                         // A reused vocabulary is what it is.
                         {"integer_centroids",
                          options.vocabulary_from.empty()
                              ? options.integer_centroids
                              : array_checks::AllBytes(content.coarse_centroids) &&
                                    array_checks::AllBytes(content.word_centroids)},
                         {"min_words", options.min_words},
                         {"max_training_descriptors", options.max_training_descriptors},
                         {"kmeans_iterations", options.kmeans_iterations},
                         {"build_coarse_probes", options.build_coarse_probes},
                         {"vocabulary_from", options.vocabulary_from},
                         {"scene_gap_m", options.scene_gap_m},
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
