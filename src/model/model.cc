#include "model/model.h"

#include <algorithm>
#include <array>
#include <cstring>
#include <limits>

#include "model/content_views.h"
#include "model/format.h"
#include "model/validation.h"
#include "util/crc32c.h"

namespace cpfloc {

namespace fmt = model_format;

namespace {

std::string Str(uint64_t value) { return std::to_string(value); }

std::string Hex(uint32_t value) {
  static constexpr char kDigits[] = "0123456789abcdef";
  std::string hex = "0x";
  for (int i = 7; i >= 0; --i) hex.push_back(kDigits[(value >> (4 * i)) & 0xf]);
  return hex;
}

struct LocatedSection {
  const fmt::SectionSpec* spec = nullptr;
  fmt::SectionEntry entry{};
};

}  // namespace

// Builds a Model from a mapping, checking everything before forming any pointer into it.
class ModelLoader {
 public:
  ModelLoader(std::unique_ptr<MappedFile> file, const ModelOpenOptions& options)
      : file_(std::move(file)), options_(options), path_(file_->path()) {}

  StatusOr<std::shared_ptr<const Model>> Load() {
    CPFLOC_RETURN_IF_ERROR(ReadHeader());
    CPFLOC_RETURN_IF_ERROR(ReadSectionTable());
    if (options_.verify_checksums) CPFLOC_RETURN_IF_ERROR(VerifyChecksums());
    CPFLOC_RETURN_IF_ERROR(ReadParams());
    CPFLOC_RETURN_IF_ERROR(BuildViews());
    CPFLOC_RETURN_IF_ERROR(ReadCameras());
    CPFLOC_RETURN_IF_ERROR(ReadImages());
    CPFLOC_RETURN_IF_ERROR(ReadMetadata());
    CPFLOC_RETURN_IF_ERROR(ReadImageCentreIndex());
    if (options_.build_image_point_index && !model_->image_centre_index_.empty()) {
      model_->image_point_index_ = ImagePointIndex::Build(model_->visibility_);
    }
    model_->format_version_ = header_.format_version;
    model_->file_ = std::move(file_);
    return std::shared_ptr<const Model>(std::move(model_));
  }

 private:
  Status Corrupt(const std::string& message) const {
    return DataLossError("model '" + path_ + "': " + message);
  }
  const std::byte* base() const { return file_->data(); }
  uint64_t size() const { return file_->size(); }
  const LocatedSection& Section(fmt::SectionId id) const {
    return sections_[static_cast<int>(id)];
  }
  std::string Label(fmt::SectionId id) const { return fmt::SectionLabel(fmt::Spec(id)); }

  Status ReadHeader() {
    if (size() < fmt::kHeaderSize) {
      return Corrupt("file has " + Str(size()) + " bytes, too small for the " +
                     Str(fmt::kHeaderSize) + "-byte model header (truncated?)");
    }
    std::memcpy(&header_, base(), sizeof(header_));
    if (std::memcmp(header_.magic, fmt::kMagic, sizeof(fmt::kMagic)) != 0) {
      return Corrupt("not a cpfloc model file (header magic is not \"CPFLOCMD\")");
    }
    // Before the header CRC: another version may lay its header out differently.
    if (header_.format_version < fmt::kMinReadableFormatVersion ||
        header_.format_version > fmt::kFormatVersion) {
      return FailedPreconditionError(
          "model '" + path_ + "' has format version " + Str(header_.format_version) +
          "; this build of cpfloc reads format versions " + Str(fmt::kMinReadableFormatVersion) +
          " to " + Str(fmt::kFormatVersion) +
          " (rebuild the model with `cpfloc build` of this version)");
    }
    const uint32_t crc = Crc32c(base(), fmt::kHeaderCrcCoverage);
    if (crc != header_.header_crc) {
      return Corrupt("header checksum mismatch (stored " + Str(header_.header_crc) +
                     ", computed " + Str(crc) + "): the header is corrupted");
    }
    if (header_.header_size != fmt::kHeaderSize ||
        header_.section_entry_size != fmt::kSectionEntrySize ||
        header_.section_table_offset != fmt::kHeaderSize) {
      return Corrupt("header: unexpected header_size " + Str(header_.header_size) +
                     " / section_entry_size " + Str(header_.section_entry_size) +
                     " / section_table_offset " + Str(header_.section_table_offset) +
                     " for format version " + Str(header_.format_version) +
                     " (expected 64 / 48 / 64)");
    }
    if ((header_.flags & ~fmt::kKnownHeaderFlags) != 0) {
      return Corrupt("header: flags are " + Hex(header_.flags) + "; format version " +
                     Str(header_.format_version) + " defines " +
                     (fmt::kKnownHeaderFlags == 0 ? std::string("none (must be 0)")
                                                  : "only " + Hex(fmt::kKnownHeaderFlags)));
    }
    if (header_.section_count > 4096) {
      return Corrupt("header: section_count " + Str(header_.section_count) +
                     " exceeds the limit 4096");
    }
    return Status::Ok();
  }

  Status ReadSectionTable() {
    const uint64_t table_bytes = uint64_t{header_.section_count} * fmt::kSectionEntrySize;
    const uint64_t table_end = fmt::kHeaderSize + table_bytes;
    if (size() < table_end) {
      return Corrupt("file truncated inside the section table: " + Str(size()) +
                     " bytes, the table of " + Str(header_.section_count) +
                     " sections ends at byte " + Str(table_end) + " (header says the file has " +
                     Str(header_.file_size) + ")");
    }
    const uint32_t crc = Crc32c(base() + fmt::kHeaderSize, table_bytes);
    if (crc != header_.section_table_crc) {
      return Corrupt("section table checksum mismatch (stored " + Str(header_.section_table_crc) +
                     ", computed " + Str(crc) + "): the section table is corrupted");
    }
    std::vector<fmt::SectionEntry> entries(header_.section_count);
    if (table_bytes > 0) std::memcpy(entries.data(), base() + fmt::kHeaderSize, table_bytes);

    // Truncation: name the first section that does not fit.
    if (size() != header_.file_size) {
      if (size() > header_.file_size) {
        return Corrupt("file has " + Str(size()) + " bytes, the header says " +
                       Str(header_.file_size) + " (trailing bytes)");
      }
      std::string where = "the end of the last section";
      for (const fmt::SectionEntry& entry : entries) {
        if (entry.offset > size() || entry.byte_size > size() - entry.offset) {
          const fmt::SectionSpec* spec = fmt::FindSpecByTag(entry.tag);
          where = spec != nullptr ? fmt::SectionLabel(*spec)
                                  : "section '" + fmt::TagText(entry.tag) + "'";
          where += " [" + Str(entry.offset) + ", " + Str(entry.offset + entry.byte_size) + ")";
          break;
        }
      }
      return Corrupt("file truncated: " + Str(size()) + " bytes, the header says " +
                     Str(header_.file_size) + "; " + where + " is missing");
    }

    for (const fmt::SectionEntry& entry : entries) {
      const fmt::SectionSpec* spec = fmt::FindSpecByTag(entry.tag);
      if (spec == nullptr) {
        return Corrupt("unknown section tag '" + fmt::TagText(entry.tag) +
                       "' (format version " + Str(fmt::kFormatVersion) + " has no such section)");
      }
      const std::string label = fmt::SectionLabel(*spec);
      LocatedSection& located = sections_[static_cast<int>(spec->id)];
      if (located.spec != nullptr) return Corrupt(label + " appears twice in the section table");
      const auto type = static_cast<fmt::ElementType>(entry.element_type);
      if (type != spec->type && type != spec->alternative_type) {
        return Corrupt(label + ": element type " + Str(entry.element_type) + " (" +
                       fmt::ElementTypeName(type) + "), expected " +
                       fmt::ElementTypeName(spec->type) +
                       (spec->alternative_type != spec->type
                            ? std::string(" or ") + fmt::ElementTypeName(spec->alternative_type)
                            : std::string()));
      }
      if (type != spec->type && header_.format_version < spec->alternative_since_version) {
        return Corrupt(label + ": element type " + fmt::ElementTypeName(type) +
                       " is defined since format version " +
                       Str(spec->alternative_since_version) + "; this file is version " +
                       Str(header_.format_version) + " (expected " +
                       fmt::ElementTypeName(spec->type) + ")");
      }
      const uint32_t expected_size =
          type == fmt::ElementType::kRecord ? spec->record_size : fmt::ScalarSize(type);
      if (entry.element_size != expected_size) {
        return Corrupt(label + ": element size " + Str(entry.element_size) + ", expected " +
                       Str(expected_size));
      }
      if (entry.element_count > std::numeric_limits<uint64_t>::max() / expected_size ||
          entry.byte_size != entry.element_count * expected_size) {
        return Corrupt(label + ": byte size " + Str(entry.byte_size) + " is not " +
                       Str(entry.element_count) + " elements x " + Str(expected_size) + " bytes");
      }
      if (entry.offset % fmt::kSectionAlignment != 0) {
        return Corrupt(label + ": offset " + Str(entry.offset) + " is not a multiple of " +
                       Str(fmt::kSectionAlignment));
      }
      if (entry.offset < table_end || entry.offset > size() ||
          entry.byte_size > size() - entry.offset) {
        return Corrupt(label + ": bytes [" + Str(entry.offset) + ", " +
                       Str(entry.offset + entry.byte_size) + ") are outside the data area [" +
                       Str(table_end) + ", " + Str(size()) + ")");
      }
      located.spec = spec;
      located.entry = entry;
    }
    for (const fmt::SectionSpec& spec : fmt::kSectionSpecs) {
      if (Section(spec.id).spec == nullptr && !spec.optional) {
        return Corrupt("missing required " + fmt::SectionLabel(spec));
      }
    }
    // Sections must not overlap (each byte belongs to at most one array); empty sections
    // hold no bytes and may share an offset with the next one.
    std::vector<const LocatedSection*> by_offset;
    for (const LocatedSection& located : sections_) {
      if (located.spec != nullptr && located.entry.byte_size > 0) by_offset.push_back(&located);
    }
    std::sort(by_offset.begin(), by_offset.end(), [](const auto* a, const auto* b) {
      return a->entry.offset < b->entry.offset;
    });
    for (size_t i = 0; i + 1 < by_offset.size(); ++i) {
      const fmt::SectionEntry& a = by_offset[i]->entry;
      const fmt::SectionEntry& b = by_offset[i + 1]->entry;
      if (a.offset + a.byte_size > b.offset) {
        return Corrupt(fmt::SectionLabel(*by_offset[i]->spec) + " overlaps " +
                       fmt::SectionLabel(*by_offset[i + 1]->spec));
      }
    }
    // The sections account for the whole file: between them only the alignment padding, and
    // the file ends where the last one does. A header claiming a file far larger than its
    // content (a sparse tail of gigabytes) is refused instead of mapped and served.
    uint64_t data_end = fmt::AlignUp(table_end);
    for (const LocatedSection* located : by_offset) {
      if (located->entry.offset > fmt::AlignUp(data_end)) {
        return Corrupt("bytes [" + Str(data_end) + ", " + Str(located->entry.offset) +
                       ") before " + fmt::SectionLabel(*located->spec) +
                       " belong to no section (only padding to a multiple of " +
                       Str(fmt::kSectionAlignment) + " may lie between sections)");
      }
      data_end = located->entry.offset + located->entry.byte_size;
    }
    if (data_end != size()) {
      return Corrupt("file has " + Str(size()) + " bytes but its sections end at byte " +
                     Str(data_end) + "; bytes [" + Str(data_end) + ", " + Str(size()) +
                     ") belong to no section");
    }
    for (const fmt::SectionEntry& entry : entries) {
      const fmt::SectionSpec* spec = fmt::FindSpecByTag(entry.tag);
      ModelSectionInfo info;
      info.tag = spec->tag_text;
      info.name = spec->name;
      info.element_type = fmt::ElementTypeName(static_cast<fmt::ElementType>(entry.element_type));
      info.element_size = entry.element_size;
      info.offset = entry.offset;
      info.bytes = entry.byte_size;
      info.count = entry.element_count;
      info.crc = entry.crc;
      model_->sections_.push_back(std::move(info));
    }
    return Status::Ok();
  }

  Status VerifyChecksums() const {
    for (const LocatedSection& located : sections_) {
      if (located.spec == nullptr) continue;  // an optional section this file lacks
      const uint32_t crc = Crc32c(base() + located.entry.offset, located.entry.byte_size);
      if (crc != located.entry.crc) {
        return Corrupt(fmt::SectionLabel(*located.spec) + ": checksum mismatch (stored " +
                       Str(located.entry.crc) + ", computed " + Str(crc) +
                       "): the section is corrupted");
      }
    }
    return Status::Ok();
  }

  // Sections have been checked for type, bounds and alignment: forming typed spans is safe.
  template <typename T>
  std::span<const T> Typed(fmt::SectionId id) const {
    const fmt::SectionEntry& entry = Section(id).entry;
    if (entry.element_count == 0) return {};
    return {reinterpret_cast<const T*>(base() + entry.offset),
            static_cast<size_t>(entry.element_count)};
  }
  fmt::ElementType TypeOf(fmt::SectionId id) const {
    return static_cast<fmt::ElementType>(Section(id).entry.element_type);
  }
  Status CheckCount(fmt::SectionId id, uint64_t expected, const std::string& how) const {
    const uint64_t count = Section(id).entry.element_count;
    if (count == expected) return Status::Ok();
    return Corrupt(Label(id) + ": has " + Str(count) + " elements, expected " + how + " = " +
                   Str(expected));
  }

  Status ReadParams() {
    CPFLOC_RETURN_IF_ERROR(CheckCount(fmt::SectionId::kParams, 1, "one record"));
    std::memcpy(&params_, base() + Section(fmt::SectionId::kParams).entry.offset, sizeof(params_));
    const std::string label = Label(fmt::SectionId::kParams);
    if (params_.descriptor_dim != fmt::kDescriptorDim) {
      return Corrupt(label + ": descriptor_dim is " + Str(params_.descriptor_dim) +
                     ", this build supports " + Str(fmt::kDescriptorDim));
    }
    CPFLOC_RETURN_IF_ERROR(CheckCount(fmt::SectionId::kEntryPointIds, params_.num_entries,
                                      "num_entries"));
    CPFLOC_RETURN_IF_ERROR(CheckCount(fmt::SectionId::kPointImageIds, params_.num_observations,
                                      "num_observations"));
    CPFLOC_RETURN_IF_ERROR(CheckCount(fmt::SectionId::kPointColmapIds, params_.num_points,
                                      "num_points"));
    CPFLOC_RETURN_IF_ERROR(CheckCount(fmt::SectionId::kImageRecords, params_.num_images,
                                      "num_images"));
    CPFLOC_RETURN_IF_ERROR(CheckCount(fmt::SectionId::kCameraRecords, params_.num_cameras,
                                      "num_cameras"));
    return Status::Ok();
  }

  Status BuildViews() {
    using fmt::SectionId;
    const uint32_t bits = params_.signature_bits;
    const uint32_t words_per_signature = bits / 64;

    VocabularyView& vocabulary = model_->vocabulary_;
    vocabulary.num_coarse = params_.num_coarse;
    vocabulary.num_words = params_.num_words;
    if (TypeOf(SectionId::kCoarseCentroids) == fmt::ElementType::kUint8) {
      vocabulary.coarse_centroids8 = Typed<uint8_t>(SectionId::kCoarseCentroids);
    } else {
      vocabulary.coarse_centroids = Typed<float>(SectionId::kCoarseCentroids);
    }
    vocabulary.coarse_word_offsets = Typed<uint32_t>(SectionId::kCoarseWordOffsets);
    if (TypeOf(SectionId::kWordCentroids) == fmt::ElementType::kUint8) {
      vocabulary.word_centroids8 = Typed<uint8_t>(SectionId::kWordCentroids);
    } else {
      vocabulary.word_centroids = Typed<float>(SectionId::kWordCentroids);
    }

    HammingEmbeddingView& hamming = model_->hamming_embedding_;
    hamming.signature_bits = bits;
    hamming.words_per_signature = words_per_signature;
    hamming.projection = Typed<float>(SectionId::kProjection);
    hamming.thresholds = Typed<float>(SectionId::kThresholds);

    InvertedFileView& inverted = model_->inverted_file_;
    inverted.num_words = params_.num_words;
    inverted.words_per_signature = words_per_signature;
    inverted.word_entry_offsets = Typed<uint32_t>(SectionId::kWordEntryOffsets);
    inverted.entry_point_ids = Typed<uint32_t>(SectionId::kEntryPointIds);
    inverted.entry_signatures = Typed<uint64_t>(SectionId::kEntrySignatures);

    VisibilityView& visibility = model_->visibility_;
    visibility.num_points = params_.num_points;
    visibility.num_images = params_.num_images;
    visibility.point_image_offsets = Typed<uint32_t>(SectionId::kPointImageOffsets);
    if (TypeOf(SectionId::kPointImageIds) == fmt::ElementType::kUint16) {
      visibility.point_image_ids16 = Typed<uint16_t>(SectionId::kPointImageIds);
    } else {
      visibility.point_image_ids32 = Typed<uint32_t>(SectionId::kPointImageIds);
    }
    visibility.image_num_points = Typed<uint32_t>(SectionId::kImageNumPoints);

    PointsView& points = model_->points_;
    points.num_points = params_.num_points;
    for (int i = 0; i < 3; ++i) points.origin[i] = params_.origin[i];
    points.offsets_xyz = Typed<float>(SectionId::kPointOffsetsXyz);

    if (TypeOf(SectionId::kPointColmapIds) == fmt::ElementType::kUint32) {
      model_->point_colmap_ids32_ = Typed<uint32_t>(SectionId::kPointColmapIds);
    } else {
      model_->point_colmap_ids64_ = Typed<uint64_t>(SectionId::kPointColmapIds);
    }
    model_->num_observations_ = params_.num_observations;
    model_->projection_seed_ = params_.projection_seed;

    const ModelViews views{vocabulary, hamming, inverted, visibility, points};
    const ArrayLabel label = [](std::string_view field) {
      const fmt::SectionSpec* spec = fmt::FindSpecByName(field);
      if (spec != nullptr) return fmt::SectionLabel(*spec);
      return fmt::SectionLabel(fmt::Spec(fmt::SectionId::kParams)) + " field " +
             std::string(field);
    };
    if (Status status = ValidateModelViews(views, label); !status.ok()) {
      return Corrupt(status.message());
    }
    return Status::Ok();
  }

  Status ReadCameras() {
    const std::string label = Label(fmt::SectionId::kCameraRecords);
    const auto params = Typed<double>(fmt::SectionId::kCameraParams);
    const std::byte* records = base() + Section(fmt::SectionId::kCameraRecords).entry.offset;
    model_->cameras_.reserve(params_.num_cameras);
    for (uint32_t i = 0; i < params_.num_cameras; ++i) {
      fmt::CameraRecord record;
      std::memcpy(&record, records + size_t{i} * sizeof(record), sizeof(record));
      if (record.params_offset > params.size() ||
          record.num_params > params.size() - record.params_offset) {
        return Corrupt(label + ": camera " + Str(i) + " parameters [" +
                       Str(record.params_offset) + ", " +
                       Str(record.params_offset + record.num_params) + ") are outside " +
                       Label(fmt::SectionId::kCameraParams) + " of " + Str(params.size()) +
                       " values");
      }
      ModelCameraInfo camera;
      camera.colmap_camera_id = record.colmap_camera_id;
      camera.model_id = record.model_id;
      camera.width = record.width;
      camera.height = record.height;
      camera.params.assign(params.begin() + static_cast<ptrdiff_t>(record.params_offset),
                           params.begin() + static_cast<ptrdiff_t>(record.params_offset +
                                                                   record.num_params));
      if (Status status = ValidateCamera(i, camera, label); !status.ok()) {
        return Corrupt(status.message());
      }
      model_->cameras_.push_back(std::move(camera));
    }
    return Status::Ok();
  }

  Status ReadImages() {
    const std::string label = Label(fmt::SectionId::kImageRecords);
    const auto names = Typed<char>(fmt::SectionId::kImageNames);
    const auto records = Typed<std::byte>(fmt::SectionId::kImageRecords);
    for (uint32_t i = 0; i < params_.num_images; ++i) {
      fmt::ImageRecord record;
      std::memcpy(&record, records.data() + size_t{i} * sizeof(record), sizeof(record));
      if (record.name_offset > names.size() || record.name_size > names.size() - record.name_offset) {
        return Corrupt(label + ": image " + Str(i) + " name bytes [" + Str(record.name_offset) +
                       ", " + Str(record.name_offset + record.name_size) + ") are outside " +
                       Label(fmt::SectionId::kImageNames) + " of " + Str(names.size()) +
                       " bytes");
      }
      const std::string_view name(names.data() + record.name_offset, record.name_size);
      if (Status status = ValidateImageFields(i, name, record.camera_index, params_.num_cameras,
                                              record.cam_from_world_rotation,
                                              record.cam_from_world_translation, label);
          !status.ok()) {
        return Corrupt(status.message());
      }
    }
    model_->image_records_ = records;
    model_->image_names_ = std::string_view(names.data(), names.size());
    return Status::Ok();
  }

  Status ReadMetadata() {
    const auto bytes = Typed<char>(fmt::SectionId::kMetadataJson);
    const std::string_view json(bytes.data(), bytes.size());
    if (Status status = ValidateMetadataJson(json, Label(fmt::SectionId::kMetadataJson));
        !status.ok()) {
      return Corrupt(status.message());
    }
    model_->metadata_json_ = json;
    return Status::Ok();
  }

  // Optional (format version 2): both sections or neither.
  Status ReadImageCentreIndex() {
    const bool has_centres = Section(fmt::SectionId::kImageCentres).spec != nullptr;
    const bool has_order = Section(fmt::SectionId::kImageKdOrder).spec != nullptr;
    if (has_centres != has_order) {
      return Corrupt((has_centres ? Label(fmt::SectionId::kImageCentres)
                                  : Label(fmt::SectionId::kImageKdOrder)) +
                     " is present without " +
                     (has_centres ? Label(fmt::SectionId::kImageKdOrder)
                                  : Label(fmt::SectionId::kImageCentres)) +
                     " (the image-centre index needs both)");
    }
    if (!has_centres) return Status::Ok();
    ImageCentreIndexView index;
    index.centres_xyz = Typed<float>(fmt::SectionId::kImageCentres);
    index.kd_order = Typed<uint32_t>(fmt::SectionId::kImageKdOrder);
    if (Status status = ValidateImageCentreIndex(
            index, params_.num_images,
            Label(fmt::SectionId::kImageCentres) + " / " + Label(fmt::SectionId::kImageKdOrder));
        !status.ok()) {
      return Corrupt(status.message());
    }
    model_->image_centre_index_ = index;
    return Status::Ok();
  }

  std::unique_ptr<MappedFile> file_;
  ModelOpenOptions options_;
  std::string path_;
  fmt::FileHeader header_{};
  fmt::ParamsRecord params_{};
  std::array<LocatedSection, fmt::kNumSections> sections_{};
  std::unique_ptr<Model> model_{new Model()};
};

StatusOr<std::shared_ptr<const Model>> Model::Open(const std::string& path,
                                                   const ModelOpenOptions& options) {
  CPFLOC_ASSIGN_OR_RETURN(std::unique_ptr<MappedFile> file, MappedFile::Open(path));
  return Open(std::move(file), options);
}

StatusOr<std::shared_ptr<const Model>> Model::Open(std::unique_ptr<MappedFile> file,
                                                   const ModelOpenOptions& options) {
  ModelLoader loader(std::move(file), options);
  return loader.Load();
}

std::string_view Model::image_name(uint32_t index) const {
  fmt::ImageRecord record;
  std::memcpy(&record, image_records_.data() + size_t{index} * sizeof(record), sizeof(record));
  return image_names_.substr(record.name_offset, record.name_size);
}

ModelImageInfo Model::image_info(uint32_t index) const {
  fmt::ImageRecord record;
  std::memcpy(&record, image_records_.data() + size_t{index} * sizeof(record), sizeof(record));
  ModelImageInfo info;
  info.name = std::string(image_names_.substr(record.name_offset, record.name_size));
  info.colmap_image_id = record.colmap_image_id;
  info.camera_index = record.camera_index;
  info.num_points_seen = visibility_.image_num_points[index];
  std::copy(std::begin(record.cam_from_world_rotation), std::end(record.cam_from_world_rotation),
            info.cam_from_world_rotation.begin());
  std::copy(std::begin(record.cam_from_world_translation),
            std::end(record.cam_from_world_translation), info.cam_from_world_translation.begin());
  return info;
}

uint64_t Model::point_colmap_id(uint32_t point) const {
  return point_colmap_ids32_.empty() && !point_colmap_ids64_.empty() ? point_colmap_ids64_[point]
                                                                     : point_colmap_ids32_[point];
}

StatusOr<ModelContent> ReadModelContent(const Model& model) {
  ModelContent content;
  const VocabularyView& vocabulary = model.vocabulary();
  content.num_words = vocabulary.num_words;
  content.coarse_centroids = vocabulary.CoarseCentroidsAsFloat();
  content.coarse_word_offsets.assign(vocabulary.coarse_word_offsets.begin(),
                                     vocabulary.coarse_word_offsets.end());
  content.word_centroids = vocabulary.WordCentroidsAsFloat();

  const HammingEmbeddingView& hamming = model.hamming_embedding();
  content.signature_bits = hamming.signature_bits;
  content.projection_seed = model.projection_seed();
  content.projection.assign(hamming.projection.begin(), hamming.projection.end());
  content.thresholds.assign(hamming.thresholds.begin(), hamming.thresholds.end());

  const InvertedFileView& inverted = model.inverted_file();
  content.word_entry_offsets.assign(inverted.word_entry_offsets.begin(),
                                    inverted.word_entry_offsets.end());
  content.entry_point_ids.assign(inverted.entry_point_ids.begin(), inverted.entry_point_ids.end());
  content.entry_signatures.assign(inverted.entry_signatures.begin(),
                                  inverted.entry_signatures.end());

  const PointsView& points = model.points();
  for (int i = 0; i < 3; ++i) content.origin[i] = points.origin[i];
  content.point_offsets_xyz.assign(points.offsets_xyz.begin(), points.offsets_xyz.end());
  content.point_colmap_ids.resize(model.num_points());
  for (uint32_t i = 0; i < model.num_points(); ++i) {
    content.point_colmap_ids[i] = model.point_colmap_id(i);
  }

  const VisibilityView& visibility = model.visibility();
  content.point_image_offsets.assign(visibility.point_image_offsets.begin(),
                                     visibility.point_image_offsets.end());
  if (!visibility.point_image_ids16.empty()) {
    content.point_image_ids.assign(visibility.point_image_ids16.begin(),
                                   visibility.point_image_ids16.end());
  } else {
    content.point_image_ids.assign(visibility.point_image_ids32.begin(),
                                   visibility.point_image_ids32.end());
  }

  content.images.reserve(model.num_images());
  for (uint32_t i = 0; i < model.num_images(); ++i) content.images.push_back(model.image_info(i));
  content.cameras = model.cameras();
  content.metadata_json = std::string(model.metadata_json());
  return content;
}

}  // namespace cpfloc
