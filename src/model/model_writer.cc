#include "model/model_writer.h"

#include <fcntl.h>
#include <signal.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cstring>
#include <filesystem>
#include <limits>
#include <memory>
#include <span>
#include <string_view>
#include <vector>

#include "model/array_checks.h"
#include "model/format.h"
#include "model/image_centre_index.h"
#include "model/validation.h"
#include "util/crc32c.h"
#include "util/progress.h"

namespace cpfloc {
namespace {

namespace fmt = model_format;

// Files above this size show a progress bar while the sections are written.
constexpr uint64_t kProgressMinBytes = 16ull << 20;
// Conversions (narrowing ids) and CRC run over chunks of this many bytes.
constexpr size_t kChunkBytes = 4u << 20;

enum class Conversion { kNone, kUint32ToUint16, kUint64ToUint32, kFloat32ToUint8 };

struct SectionPlan {
  const fmt::SectionSpec* spec = nullptr;
  fmt::ElementType type = fmt::ElementType::kUint8;
  uint32_t element_size = 1;
  uint64_t count = 0;
  const void* source = nullptr;  // `count` elements, of the source width when converting
  Conversion conversion = Conversion::kNone;
  uint64_t offset = 0;
  uint32_t crc = 0;

  uint64_t bytes() const { return count * element_size; }
};

template <typename T>
SectionPlan Plan(fmt::SectionId id, const std::vector<T>& values, fmt::ElementType type) {
  SectionPlan plan;
  plan.spec = &fmt::Spec(id);
  plan.type = type;
  plan.element_size = sizeof(T);
  plan.count = values.size();
  plan.source = values.data();
  return plan;
}

SectionPlan PlanRecords(fmt::SectionId id, const std::vector<std::byte>& bytes,
                        uint32_t record_size) {
  SectionPlan plan;
  plan.spec = &fmt::Spec(id);
  plan.type = fmt::ElementType::kRecord;
  plan.element_size = record_size;
  plan.count = bytes.size() / record_size;
  plan.source = bytes.data();
  return plan;
}

template <typename Record>
void AppendRecord(std::vector<std::byte>& out, const Record& record) {
  const size_t at = out.size();
  out.resize(at + sizeof(Record));
  std::memcpy(out.data() + at, &record, sizeof(Record));
}

std::string ErrnoText() { return std::strerror(errno); }

// Owns the temporary file: closes it and, unless committed, removes it.
class TempFile {
 public:
  explicit TempFile(std::string path) : path_(std::move(path)) {}
  ~TempFile() {
    if (fd_ >= 0) ::close(fd_);
    if (!committed_) ::unlink(path_.c_str());
  }
  TempFile(const TempFile&) = delete;
  TempFile& operator=(const TempFile&) = delete;

  Status Create() {
    fd_ = ::open(path_.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
    if (fd_ < 0) return FailedPreconditionError("cannot create '" + path_ + "': " + ErrnoText());
    return Status::Ok();
  }

  Status WriteAt(uint64_t offset, const void* data, size_t size) {
    const auto* p = static_cast<const char*>(data);
    while (size > 0) {
      const ssize_t n = ::pwrite(fd_, p, std::min<size_t>(size, 1u << 30),
                                 static_cast<off_t>(offset));
      if (n < 0) {
        if (errno == EINTR) continue;
        return DataLossError("cannot write '" + path_ + "' at byte " + std::to_string(offset) +
                             ": " + ErrnoText());
      }
      p += n;
      offset += static_cast<uint64_t>(n);
      size -= static_cast<size_t>(n);
    }
    return Status::Ok();
  }

  // Sets the final length (the last section may end in a hole that was never written).
  Status Truncate(uint64_t size) {
    if (::ftruncate(fd_, static_cast<off_t>(size)) != 0) {
      return DataLossError("cannot set the size of '" + path_ + "': " + ErrnoText());
    }
    return Status::Ok();
  }

  Status SyncAndClose() {
    if (::fsync(fd_) != 0) return DataLossError("cannot fsync '" + path_ + "': " + ErrnoText());
    const int fd = fd_;
    fd_ = -1;
    if (::close(fd) != 0) return DataLossError("cannot close '" + path_ + "': " + ErrnoText());
    return Status::Ok();
  }

  Status RenameTo(const std::string& target) {
    if (::rename(path_.c_str(), target.c_str()) != 0) {
      return FailedPreconditionError("cannot rename '" + path_ + "' to '" + target +
                                     "': " + ErrnoText());
    }
    committed_ = true;
    return Status::Ok();
  }

 private:
  std::string path_;
  int fd_ = -1;
  bool committed_ = false;
};

// Elements [first, first + count) of `source` (From) converted to To in `buffer`; the plan has
// checked that every value fits.
template <typename From, typename To>
const void* Narrowed(const void* source, uint64_t first, uint64_t count,
                     std::vector<std::byte>& buffer) {
  buffer.resize(static_cast<size_t>(count * sizeof(To)));
  const auto* in = static_cast<const From*>(source) + first;
  auto* out = reinterpret_cast<To*>(buffer.data());
  for (uint64_t i = 0; i < count; ++i) out[i] = static_cast<To>(in[i]);
  return buffer.data();
}

// Writes one section's bytes at its offset, computing its CRC on the way.
Status WriteSection(TempFile& file, SectionPlan& plan, Progress* progress) {
  const uint64_t total = plan.bytes();
  std::vector<std::byte> buffer;
  uint32_t crc = 0;
  uint64_t done = 0;
  while (done < total) {
    const uint64_t elements_done = done / plan.element_size;
    const uint64_t elements =
        std::min<uint64_t>(plan.count - elements_done, std::max<uint64_t>(1, kChunkBytes / plan.element_size));
    const size_t bytes = static_cast<size_t>(elements * plan.element_size);
    const void* chunk = nullptr;
    switch (plan.conversion) {
      case Conversion::kNone:
        chunk = static_cast<const std::byte*>(plan.source) + done;
        break;
      case Conversion::kUint32ToUint16:
        chunk = Narrowed<uint32_t, uint16_t>(plan.source, elements_done, elements, buffer);
        break;
      case Conversion::kUint64ToUint32:
        chunk = Narrowed<uint64_t, uint32_t>(plan.source, elements_done, elements, buffer);
        break;
      case Conversion::kFloat32ToUint8:  // exact: the plan checked every value is a byte
        chunk = Narrowed<float, uint8_t>(plan.source, elements_done, elements, buffer);
        break;
    }
    crc = Crc32c(chunk, bytes, crc);
    CPFLOC_RETURN_IF_ERROR(file.WriteAt(plan.offset + done, chunk, bytes));
    done += bytes;
    if (progress != nullptr) progress->Advance(bytes);
  }
  plan.crc = crc;
  return Status::Ok();
}

// The temporary file's name: `path.tmp-<pid>` (RemoveStaleModelTempFiles parses it back).
std::string TempFilePrefix(const std::string& path) { return path + ".tmp-"; }

// The pid of a `<prefix><digits>` name, or 0 when the suffix is not a pid.
pid_t PidOfTempFileName(std::string_view name, std::string_view prefix) {
  if (name.size() <= prefix.size() || name.substr(0, prefix.size()) != prefix) return 0;
  const std::string_view digits = name.substr(prefix.size());
  pid_t pid = 0;
  const auto [end, ec] = std::from_chars(digits.data(), digits.data() + digits.size(), pid);
  if (ec != std::errc() || end != digits.data() + digits.size() || pid <= 0) return 0;
  return pid;
}

bool ProcessIsGone(pid_t pid) { return ::kill(pid, 0) != 0 && errno == ESRCH; }

}  // namespace

// Why stale files are removed at the next write rather than by a SIGINT/SIGTERM handler around
// the write: a handler cannot cover SIGKILL, a crash or a power loss, and a library installing
// process-wide handlers would fight those of its caller (the server's graceful shutdown). The
// next `cpfloc build` of the same model cleans up whatever the killed one left.
std::vector<std::string> RemoveStaleModelTempFiles(const std::string& path) {
  namespace fs = std::filesystem;
  const fs::path target(path);
  const fs::path directory = target.has_parent_path() ? target.parent_path() : fs::path(".");
  const std::string prefix = TempFilePrefix(target.filename().string());
  std::vector<std::string> removed;
  std::error_code ec;
  for (fs::directory_iterator it(directory, ec), end; !ec && it != end; it.increment(ec)) {
    const std::string name = it->path().filename().string();
    const pid_t pid = PidOfTempFileName(name, prefix);
    if (pid == 0 || pid == ::getpid() || !ProcessIsGone(pid)) continue;
    std::error_code type_ec;
    if (it->symlink_status(type_ec).type() != fs::file_type::regular) continue;
    // A stale name built from `path` itself, so the caller sees the path it would write.
    const std::string stale = TempFilePrefix(path) + name.substr(prefix.size());
    std::error_code remove_ec;
    if (fs::remove(it->path(), remove_ec)) removed.push_back(stale);
  }
  return removed;
}

Status WriteModel(const ModelContent& content, const std::string& path,
                  const WriteModelOptions& options) {
  if (options.format_version < fmt::kMinReadableFormatVersion ||
      options.format_version > fmt::kFormatVersion) {
    return InvalidArgumentError("WriteModelOptions.format_version is " +
                                std::to_string(options.format_version) + "; must be in [" +
                                std::to_string(fmt::kMinReadableFormatVersion) + ", " +
                                std::to_string(fmt::kFormatVersion) + "]");
  }
  if (Status status = ValidateModelContent(content); !status.ok()) {
    return status.WithContext("model content for '" + path + "' is invalid");
  }

  // Small sections are serialised into buffers first; big arrays are written from the content.
  const auto num_images = static_cast<uint32_t>(content.images.size());
  fmt::ParamsRecord params{};
  params.num_words = content.num_words;
  params.num_coarse = content.num_coarse();
  params.signature_bits = content.signature_bits;
  params.num_points = content.num_points();
  params.num_images = num_images;
  params.num_cameras = static_cast<uint32_t>(content.cameras.size());
  params.num_entries = content.num_entries();
  params.num_observations = content.num_observations();
  params.projection_seed = content.projection_seed;
  for (int i = 0; i < 3; ++i) params.origin[i] = content.origin[i];
  params.descriptor_dim = fmt::kDescriptorDim;
  std::vector<std::byte> params_bytes;
  AppendRecord(params_bytes, params);

  std::vector<uint32_t> image_num_points;
  std::vector<std::byte> image_records;
  std::vector<char> image_names;
  image_num_points.reserve(num_images);
  image_records.reserve(size_t{num_images} * sizeof(fmt::ImageRecord));
  for (const ModelImageInfo& image : content.images) {
    fmt::ImageRecord record{};
    record.name_offset = image_names.size();
    record.name_size = static_cast<uint32_t>(image.name.size());
    record.colmap_image_id = image.colmap_image_id;
    record.camera_index = image.camera_index;
    std::copy(image.cam_from_world_rotation.begin(), image.cam_from_world_rotation.end(),
              record.cam_from_world_rotation);
    std::copy(image.cam_from_world_translation.begin(), image.cam_from_world_translation.end(),
              record.cam_from_world_translation);
    AppendRecord(image_records, record);
    image_names.insert(image_names.end(), image.name.begin(), image.name.end());
    image_num_points.push_back(image.num_points_seen);
  }

  std::vector<std::byte> camera_records;
  std::vector<double> camera_params;
  for (const ModelCameraInfo& camera : content.cameras) {
    fmt::CameraRecord record{};
    record.colmap_camera_id = camera.colmap_camera_id;
    record.model_id = camera.model_id;
    record.width = camera.width;
    record.height = camera.height;
    record.params_offset = camera_params.size();
    record.num_params = static_cast<uint32_t>(camera.params.size());
    AppendRecord(camera_records, record);
    camera_params.insert(camera_params.end(), camera.params.begin(), camera.params.end());
  }
  const std::vector<char> metadata(content.metadata_json.begin(), content.metadata_json.end());

  using fmt::ElementType;
  using fmt::SectionId;
  std::vector<SectionPlan> plans;
  plans.push_back(PlanRecords(SectionId::kParams, params_bytes, sizeof(fmt::ParamsRecord)));
  // Centroids that are all bytes (integer centroids) as uint8 from version 3: the same values in
  // a quarter of the bytes.
  const auto plan_centroids = [&](SectionId id, const std::vector<float>& centroids) {
    SectionPlan plan = Plan(id, centroids, ElementType::kFloat32);
    if (options.format_version >= fmt::Spec(id).alternative_since_version &&
        array_checks::AllBytes(centroids)) {
      plan.type = ElementType::kUint8;
      plan.element_size = 1;
      plan.conversion = Conversion::kFloat32ToUint8;
    }
    return plan;
  };
  plans.push_back(plan_centroids(SectionId::kCoarseCentroids, content.coarse_centroids));
  plans.push_back(Plan(SectionId::kCoarseWordOffsets, content.coarse_word_offsets, ElementType::kUint32));
  plans.push_back(plan_centroids(SectionId::kWordCentroids, content.word_centroids));
  plans.push_back(Plan(SectionId::kProjection, content.projection, ElementType::kFloat32));
  plans.push_back(Plan(SectionId::kThresholds, content.thresholds, ElementType::kFloat32));
  plans.push_back(Plan(SectionId::kWordEntryOffsets, content.word_entry_offsets, ElementType::kUint32));
  plans.push_back(Plan(SectionId::kEntryPointIds, content.entry_point_ids, ElementType::kUint32));
  plans.push_back(Plan(SectionId::kEntrySignatures, content.entry_signatures, ElementType::kUint64));
  plans.push_back(Plan(SectionId::kPointOffsetsXyz, content.point_offsets_xyz, ElementType::kFloat32));
  {
    SectionPlan plan = Plan(SectionId::kPointColmapIds, content.point_colmap_ids, ElementType::kUint64);
    if (array_checks::MaxValue(content.point_colmap_ids) <= std::numeric_limits<uint32_t>::max()) {
      plan.type = ElementType::kUint32;
      plan.element_size = 4;
      plan.conversion = Conversion::kUint64ToUint32;
    }
    plans.push_back(plan);
  }
  plans.push_back(Plan(SectionId::kPointImageOffsets, content.point_image_offsets, ElementType::kUint32));
  {
    SectionPlan plan = Plan(SectionId::kPointImageIds, content.point_image_ids, ElementType::kUint32);
    if (num_images <= std::numeric_limits<uint16_t>::max()) {
      plan.type = ElementType::kUint16;
      plan.element_size = 2;
      plan.conversion = Conversion::kUint32ToUint16;
    }
    plans.push_back(plan);
  }
  plans.push_back(Plan(SectionId::kImageNumPoints, image_num_points, ElementType::kUint32));
  plans.push_back(PlanRecords(SectionId::kImageRecords, image_records, sizeof(fmt::ImageRecord)));
  plans.push_back(Plan(SectionId::kImageNames, image_names, ElementType::kUint8));
  plans.push_back(PlanRecords(SectionId::kCameraRecords, camera_records, sizeof(fmt::CameraRecord)));
  plans.push_back(Plan(SectionId::kCameraParams, camera_params, ElementType::kFloat64));
  plans.push_back(Plan(SectionId::kMetadataJson, metadata, ElementType::kUint8));
  const ImageCentreIndexArrays centre_index = BuildImageCentreIndex(content.images, content.origin);
  plans.push_back(Plan(SectionId::kImageCentres, centre_index.centres_xyz, ElementType::kFloat32));
  plans.push_back(Plan(SectionId::kImageKdOrder, centre_index.kd_order, ElementType::kUint32));
  // Every section of the version asked for, nothing newer.
  std::erase_if(plans, [&](const SectionPlan& plan) {
    return plan.spec->since_version > options.format_version;
  });

  // Layout: header, table, then each section at the next multiple of 64.
  const uint64_t table_bytes = plans.size() * uint64_t{fmt::kSectionEntrySize};
  uint64_t position = fmt::kHeaderSize + table_bytes;
  uint64_t data_bytes = 0;
  for (SectionPlan& plan : plans) {
    plan.offset = fmt::AlignUp(position);
    position = plan.offset + plan.bytes();
    data_bytes += plan.bytes();
  }
  const uint64_t file_size = position;

  const std::filesystem::path target(path);
  RemoveStaleModelTempFiles(path);
  const std::string temp_path = TempFilePrefix(path) + std::to_string(::getpid());
  TempFile file(temp_path);
  CPFLOC_RETURN_IF_ERROR(file.Create());
  {
    std::unique_ptr<Progress> progress;
    if (file_size >= kProgressMinBytes) {
      progress = std::make_unique<Progress>("writing model " + path, data_bytes);
    }
    for (SectionPlan& plan : plans) {
      CPFLOC_RETURN_IF_ERROR(WriteSection(file, plan, progress.get()));
    }
    // Zero padding is implicit (holes of the sparse file read as 0) except after the table,
    // which is written below, and none follows the last section: file_size ends at its data.
  }

  std::vector<fmt::SectionEntry> table(plans.size());
  for (size_t i = 0; i < plans.size(); ++i) {
    fmt::SectionEntry& entry = table[i];
    entry = {};
    entry.tag = plans[i].spec->tag;
    entry.element_type = static_cast<uint32_t>(plans[i].type);
    entry.element_size = plans[i].element_size;
    entry.crc = plans[i].crc;
    entry.element_count = plans[i].count;
    entry.offset = plans[i].offset;
    entry.byte_size = plans[i].bytes();
  }
  fmt::FileHeader header{};
  std::memcpy(header.magic, fmt::kMagic, sizeof(header.magic));
  header.format_version = options.format_version;
  header.header_size = fmt::kHeaderSize;
  header.section_count = static_cast<uint32_t>(plans.size());
  header.section_entry_size = fmt::kSectionEntrySize;
  header.file_size = file_size;
  header.section_table_offset = fmt::kHeaderSize;
  header.section_table_crc = Crc32c(table.data(), table_bytes);
  header.header_crc = Crc32c(&header, fmt::kHeaderCrcCoverage);
  CPFLOC_RETURN_IF_ERROR(file.WriteAt(fmt::kHeaderSize, table.data(), table_bytes));
  CPFLOC_RETURN_IF_ERROR(file.WriteAt(0, &header, sizeof(header)));
  CPFLOC_RETURN_IF_ERROR(file.Truncate(file_size));
  CPFLOC_RETURN_IF_ERROR(file.SyncAndClose());
  CPFLOC_RETURN_IF_ERROR(file.RenameTo(path));

  // Make the rename itself durable.
  const std::string directory =
      target.has_parent_path() ? target.parent_path().string() : std::string(".");
  const int dir_fd = ::open(directory.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dir_fd >= 0) {
    ::fsync(dir_fd);
    ::close(dir_fd);
  }
  return Status::Ok();
}

}  // namespace cpfloc
