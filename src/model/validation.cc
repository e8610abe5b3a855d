#include "model/validation.h"

#include <nlohmann/json.hpp>

#include <limits>
#include <span>

#include "model/array_checks.h"

namespace cpfloc {
namespace {

constexpr uint64_t kDim = ModelContent::kDescriptorDim;

std::string Str(uint64_t value) { return std::to_string(value); }

Status SizeError(const std::string& label, uint64_t size, uint64_t expected,
                 const std::string& expected_how) {
  return InvalidArgumentError(label + ": has " + Str(size) + " elements, expected " +
                              expected_how + " = " + Str(expected));
}

Status CheckSize(const ArrayLabel& label, std::string_view field, uint64_t size,
                 uint64_t expected, const std::string& expected_how) {
  if (size == expected) return Status::Ok();
  return SizeError(label(field), size, expected, expected_how);
}

// An offsets array of `count + 1` entries indexing an array of `target_size` elements.
Status CheckOffsets(const ArrayLabel& label, std::string_view field,
                    std::span<const uint32_t> offsets, uint64_t count, const std::string& count_name,
                    uint64_t target_size, const std::string& target_name) {
  CPFLOC_RETURN_IF_ERROR(
      CheckSize(label, field, offsets.size(), count + 1, count_name + " + 1"));
  if (offsets.front() != 0) {
    return InvalidArgumentError(label(field) + ": element 0 is " + Str(offsets.front()) +
                                ", must be 0");
  }
  if (const size_t i = array_checks::FirstDecrease(offsets); i != offsets.size()) {
    return InvalidArgumentError(label(field) + ": element " + Str(i + 1) + " is " +
                                Str(offsets[i + 1]) + ", less than element " + Str(i) + " (" +
                                Str(offsets[i]) + "); offsets must be non-decreasing");
  }
  if (offsets.back() != target_size) {
    return InvalidArgumentError(label(field) + ": last element (" + Str(count) + ") is " +
                                Str(offsets.back()) + ", must equal the size of " + target_name +
                                " = " + Str(target_size));
  }
  return Status::Ok();
}

template <typename T>
Status CheckIdsBelow(const ArrayLabel& label, std::string_view field, std::span<const T> ids,
                     uint64_t limit, const std::string& limit_name) {
  const size_t i = array_checks::FirstAtLeast(ids, limit);
  if (i == ids.size()) return Status::Ok();
  return InvalidArgumentError(label(field) + ": element " + Str(i) + " is " + Str(ids[i]) +
                              ", must be < " + limit_name + " = " + Str(limit));
}

Status CheckFinite(const ArrayLabel& label, std::string_view field, std::span<const float> values) {
  const size_t i = array_checks::FirstNonFinite(values);
  if (i == values.size()) return Status::Ok();
  return InvalidArgumentError(label(field) + ": element " + Str(i) + " is " +
                              std::to_string(values[i]) + ", must be finite");
}

Status CheckUtf8(std::string_view text, const std::string& what) {
  const size_t i = array_checks::FirstInvalidUtf8(std::span<const char>(text.data(), text.size()));
  if (i == text.size()) return Status::Ok();
  return InvalidArgumentError(what + ": invalid UTF-8 at byte " + Str(i) + " of " +
                              Str(text.size()));
}

}  // namespace

Status ValidateModelViews(const ModelViews& views, const ArrayLabel& label) {
  const VocabularyView& vocabulary = views.vocabulary;
  const HammingEmbeddingView& hamming = views.hamming_embedding;
  const InvertedFileView& inverted = views.inverted_file;
  const VisibilityView& visibility = views.visibility;
  const PointsView& points = views.points;

  // Vocabulary.
  if (vocabulary.num_coarse == 0) {
    return InvalidArgumentError(label("coarse_word_offsets") +
                                ": the vocabulary has no coarse cell (need num_coarse >= 1)");
  }
  if (vocabulary.num_words == 0) {
    return InvalidArgumentError(label("num_words") + ": the vocabulary has no word (need >= 1)");
  }
  if (!vocabulary.coarse_centroids.empty() && !vocabulary.coarse_centroids8.empty()) {
    return InvalidArgumentError(label("coarse_centroids") + ": both float and uint8 centroids are set");
  }
  if (!vocabulary.word_centroids.empty() && !vocabulary.word_centroids8.empty()) {
    return InvalidArgumentError(label("word_centroids") + ": both float and uint8 centroids are set");
  }
  CPFLOC_RETURN_IF_ERROR(CheckSize(label, "coarse_centroids", vocabulary.coarse_centroid_values(),
                                   uint64_t{vocabulary.num_coarse} * kDim, "num_coarse x 128"));
  CPFLOC_RETURN_IF_ERROR(CheckOffsets(label, "coarse_word_offsets", vocabulary.coarse_word_offsets,
                                      vocabulary.num_coarse, "num_coarse", vocabulary.num_words,
                                      "the vocabulary (num_words)"));
  CPFLOC_RETURN_IF_ERROR(CheckSize(label, "word_centroids", vocabulary.word_centroid_values(),
                                   uint64_t{vocabulary.num_words} * kDim, "num_words x 128"));
  CPFLOC_RETURN_IF_ERROR(CheckFinite(label, "coarse_centroids", vocabulary.coarse_centroids));
  CPFLOC_RETURN_IF_ERROR(CheckFinite(label, "word_centroids", vocabulary.word_centroids));

  // Hamming embedding.
  const uint32_t bits = hamming.signature_bits;
  if (bits != 64 && bits != 128) {
    return InvalidArgumentError(label("signature_bits") + ": is " + Str(bits) +
                                ", must be 64 or 128");
  }
  if (hamming.words_per_signature != bits / 64 || inverted.words_per_signature != bits / 64) {
    return InvalidArgumentError(label("signature_bits") +
                                ": words_per_signature does not match B / 64 = " + Str(bits / 64));
  }
  CPFLOC_RETURN_IF_ERROR(CheckSize(label, "projection", hamming.projection.size(),
                                   uint64_t{bits} * kDim, "B x 128 = " + Str(bits) + " x 128"));
  CPFLOC_RETURN_IF_ERROR(CheckSize(label, "thresholds", hamming.thresholds.size(),
                                   uint64_t{vocabulary.num_words} * bits, "num_words x B"));
  CPFLOC_RETURN_IF_ERROR(CheckFinite(label, "projection", hamming.projection));
  CPFLOC_RETURN_IF_ERROR(CheckFinite(label, "thresholds", hamming.thresholds));

  // Points.
  for (int i = 0; i < 3; ++i) {
    if (array_checks::FirstNonFinite(std::span<const double>(&points.origin[i], 1)) == 0) {
      return InvalidArgumentError(label("origin") + ": coordinate " + Str(i) + " is not finite");
    }
  }
  if (points.num_points > std::numeric_limits<uint32_t>::max() - 1) {
    return InvalidArgumentError(label("point_offsets_xyz") + ": " + Str(points.num_points) +
                                " points, at most 4294967294 fit the uint32 offsets");
  }
  CPFLOC_RETURN_IF_ERROR(CheckSize(label, "point_offsets_xyz", points.offsets_xyz.size(),
                                   uint64_t{points.num_points} * 3, "num_points x 3"));
  CPFLOC_RETURN_IF_ERROR(CheckFinite(label, "point_offsets_xyz", points.offsets_xyz));

  // Inverted file.
  if (inverted.num_words != vocabulary.num_words) {
    return InvalidArgumentError(label("word_entry_offsets") + ": inverted file has " +
                                Str(inverted.num_words) + " words, the vocabulary " +
                                Str(vocabulary.num_words));
  }
  const uint64_t num_entries = inverted.entry_point_ids.size();
  if (num_entries > std::numeric_limits<uint32_t>::max()) {
    return InvalidArgumentError(label("entry_point_ids") + ": " + Str(num_entries) +
                                " entries, at most 4294967295 fit the uint32 offsets");
  }
  CPFLOC_RETURN_IF_ERROR(CheckOffsets(label, "word_entry_offsets", inverted.word_entry_offsets,
                                      inverted.num_words, "num_words", num_entries,
                                      "entry_point_ids"));
  CPFLOC_RETURN_IF_ERROR(CheckSize(label, "entry_signatures", inverted.entry_signatures.size(),
                                   num_entries * inverted.words_per_signature,
                                   "num_entries x B / 64"));
  CPFLOC_RETURN_IF_ERROR(CheckIdsBelow(label, "entry_point_ids", inverted.entry_point_ids,
                                       points.num_points, "num_points"));

  // Visibility.
  if (visibility.num_points != points.num_points) {
    return InvalidArgumentError(label("point_image_offsets") + ": visibility has " +
                                Str(visibility.num_points) + " points, the model " +
                                Str(points.num_points));
  }
  if (!visibility.point_image_ids16.empty() && !visibility.point_image_ids32.empty()) {
    return InvalidArgumentError(label("point_image_ids") + ": both 16- and 32-bit ids are set");
  }
  const uint64_t num_observations =
      visibility.point_image_ids16.size() + visibility.point_image_ids32.size();
  if (num_observations > std::numeric_limits<uint32_t>::max()) {
    return InvalidArgumentError(label("point_image_ids") + ": " + Str(num_observations) +
                                " observations, at most 4294967295 fit the uint32 offsets");
  }
  CPFLOC_RETURN_IF_ERROR(CheckOffsets(label, "point_image_offsets", visibility.point_image_offsets,
                                      visibility.num_points, "num_points", num_observations,
                                      "point_image_ids"));
  if (!visibility.point_image_ids16.empty()) {
    CPFLOC_RETURN_IF_ERROR(CheckIdsBelow(label, "point_image_ids", visibility.point_image_ids16,
                                         visibility.num_images, "num_images"));
  } else {
    CPFLOC_RETURN_IF_ERROR(CheckIdsBelow(label, "point_image_ids", visibility.point_image_ids32,
                                         visibility.num_images, "num_images"));
  }
  CPFLOC_RETURN_IF_ERROR(CheckSize(label, "image_num_points", visibility.image_num_points.size(),
                                   visibility.num_images, "num_images"));
  return Status::Ok();
}

Status ValidateImageFields(uint32_t index, std::string_view name, uint32_t camera_index,
                           uint32_t num_cameras, const double* rotation,
                           const double* translation, const std::string& label) {
  // Called once per image at open: build message text only on failure.
  auto what = [&] { return label + ": image " + Str(index); };
  if (name.empty()) return InvalidArgumentError(what() + ": empty name");
  if (array_checks::FirstInvalidUtf8(std::span<const char>(name.data(), name.size())) !=
      name.size()) {
    CPFLOC_RETURN_IF_ERROR(CheckUtf8(name, what() + " name"));
  }
  if (camera_index >= num_cameras) {
    return InvalidArgumentError(what() + " ('" + std::string(name) + "'): camera_index is " +
                                Str(camera_index) + ", must be < the number of cameras = " +
                                Str(num_cameras));
  }
  if (array_checks::FirstNonFinite(std::span<const double>(rotation, 4)) != 4 ||
      array_checks::FirstNonFinite(std::span<const double>(translation, 3)) != 3) {
    return InvalidArgumentError(what() + " ('" + std::string(name) +
                                "'): cam_from_world is not finite");
  }
  return Status::Ok();
}

int CameraModelNumParams(int32_t model_id) {
  // COLMAP's models, indexed by colmap::CameraModelId.
  static constexpr int kNumParams[] = {3, 4, 4, 5, 8, 8, 12, 5, 4, 5, 12};
  if (model_id < 0 || model_id >= static_cast<int32_t>(std::size(kNumParams))) return -1;
  return kNumParams[model_id];
}

Status ValidateCamera(uint32_t index, const ModelCameraInfo& camera, const std::string& label) {
  const std::string what = label + ": camera " + Str(index) + " (COLMAP id " +
                           Str(camera.colmap_camera_id) + ")";
  const int expected = CameraModelNumParams(camera.model_id);
  if (expected < 0) {
    return InvalidArgumentError(what + ": model_id " + std::to_string(camera.model_id) +
                                " is not a COLMAP camera model (0..10)");
  }
  if (camera.params.size() != static_cast<size_t>(expected)) {
    return InvalidArgumentError(what + ": " + Str(camera.params.size()) +
                                " parameters, model " + std::to_string(camera.model_id) +
                                " takes " + std::to_string(expected));
  }
  if (const size_t i = array_checks::FirstNonFinite(camera.params); i != camera.params.size()) {
    return InvalidArgumentError(what + ": parameter " + Str(i) + " is not finite");
  }
  if (camera.width == 0 || camera.height == 0) {
    return InvalidArgumentError(what + ": size " + Str(camera.width) + " x " +
                                Str(camera.height) + " must be positive");
  }
  return Status::Ok();
}

Status ValidateMetadataJson(std::string_view json, const std::string& label) {
  CPFLOC_RETURN_IF_ERROR(CheckUtf8(json, label));
  // Parsing without exceptions: a parse error yields a "discarded" value.
  const nlohmann::json parsed = nlohmann::json::parse(json.begin(), json.end(), nullptr,
                                                      /*allow_exceptions=*/false);
  if (parsed.is_discarded()) return InvalidArgumentError(label + ": not valid JSON");
  if (!parsed.is_object()) return InvalidArgumentError(label + ": must be a JSON object");
  return Status::Ok();
}

Status ValidateModelContent(const ModelContent& content) {
  const ArrayLabel label = [](std::string_view field) { return std::string(field); };
  if (content.word_centroids.size() % kDim != 0) {
    return InvalidArgumentError("word_centroids: " + Str(content.word_centroids.size()) +
                                " elements is not a multiple of 128");
  }
  if (content.word_centroids.size() / kDim != content.num_words) {
    return SizeError("word_centroids", content.word_centroids.size(),
                     uint64_t{content.num_words} * kDim, "num_words x 128");
  }
  if (content.coarse_word_offsets.empty()) {
    return InvalidArgumentError("coarse_word_offsets: empty, needs num_coarse + 1 >= 2 elements");
  }
  if (content.point_offsets_xyz.size() % 3 != 0) {
    return InvalidArgumentError("point_offsets_xyz: " + Str(content.point_offsets_xyz.size()) +
                                " elements is not a multiple of 3");
  }
  if (content.point_offsets_xyz.size() / 3 > std::numeric_limits<uint32_t>::max() - 1) {
    return InvalidArgumentError("point_offsets_xyz: too many points for uint32 ids");
  }
  if (content.images.size() > std::numeric_limits<uint32_t>::max() ||
      content.cameras.size() > std::numeric_limits<uint32_t>::max()) {
    return InvalidArgumentError("images/cameras: too many for uint32 indices");
  }
  CPFLOC_RETURN_IF_ERROR(ValidateModelViews(MakeViews(content).views(), label));
  CPFLOC_RETURN_IF_ERROR(CheckSize(label, "point_colmap_ids", content.point_colmap_ids.size(),
                                   content.num_points(), "num_points"));

  const auto num_cameras = static_cast<uint32_t>(content.cameras.size());
  for (uint32_t i = 0; i < content.cameras.size(); ++i) {
    CPFLOC_RETURN_IF_ERROR(ValidateCamera(i, content.cameras[i], "cameras"));
  }
  // Every image some point sees is a candidate of the voting stage, which divides by
  // sqrt(|P^d|): such an image must see at least one point.
  std::vector<bool> observed(content.images.size(), false);
  for (const uint32_t image : content.point_image_ids) observed[image] = true;
  for (uint32_t i = 0; i < content.images.size(); ++i) {
    const ModelImageInfo& image = content.images[i];
    CPFLOC_RETURN_IF_ERROR(ValidateImageFields(i, image.name, image.camera_index, num_cameras,
                                               image.cam_from_world_rotation.data(),
                                               image.cam_from_world_translation.data(), "images"));
    if (observed[i] && image.num_points_seen == 0) {
      return InvalidArgumentError("images: image " + Str(i) + " ('" + image.name +
                                  "') is seen by points of point_image_ids but has "
                                  "num_points_seen = 0 (must be >= 1)");
    }
  }
  return ValidateMetadataJson(content.metadata_json, "metadata_json");
}

}  // namespace cpfloc
