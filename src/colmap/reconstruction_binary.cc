// COLMAP's binary model (little-endian), as written by COLMAP 3.x:
//   cameras.bin:  uint64 count; per camera: uint32 camera_id, int32 model_id, uint64 width,
//                 uint64 height, double params[num_params(model)]
//   images.bin:   uint64 count; per image: uint32 image_id, double qw qx qy qz, double tx ty tz,
//                 uint32 camera_id, NUL-terminated name, uint64 num_points2D; per point2D:
//                 double x, double y, uint64 point3D_id (UINT64_MAX = none, our -1)
//   points3D.bin: uint64 count; per point: uint64 point3D_id, double x y z, uint8 r g b,
//                 double error, uint64 track_length; per element: uint32 image_id,
//                 uint32 point2D_idx
#include <bit>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <limits>
#include <optional>
#include <unordered_map>
#include <unordered_set>

#include "colmap/reconstruction_checks.h"
#include "colmap/reconstruction_io.h"
#include "colmap/text_io.h"
#include "util/progress.h"

static_assert(std::endian::native == std::endian::little,
              "COLMAP binary files are little-endian; this reader copies values as they are");

namespace cpfloc::colmap {
namespace {

using internal::BufferedFileWriter;
using internal::FileContents;

constexpr uint64_t kNoPoint3D = std::numeric_limits<uint64_t>::max();

// Sequential reads over a whole file; every failure names the file, record and byte offset.
class RecordReader {
 public:
  RecordReader(const std::string& path, std::string_view bytes) : path_(path), bytes_(bytes) {}

  void BeginRecord(uint64_t index, uint64_t count) {
    record_ = index;
    count_ = count;
    id_name_ = nullptr;
  }
  // Names the record in messages ("image_id 12"); kept as parts since it is set per record.
  void SetRecordId(const char* name, uint64_t id) {
    id_name_ = name;
    id_ = id;
  }

  template <typename T>
  bool Read(const char* field, T* value) {
    if (remaining() < sizeof(T)) return Truncated(field, sizeof(T));
    std::memcpy(value, bytes_.data() + offset_, sizeof(T));
    offset_ += sizeof(T);
    return true;
  }
  bool ReadName(std::string* name) {
    const size_t end = bytes_.find('\0', offset_);
    if (end == std::string_view::npos)
      return Fail("NAME has no terminating NUL before the end of the file");
    name->assign(bytes_.data() + offset_, end - offset_);
    offset_ = end + 1;
    return true;
  }
  // Checks that `count` items of `item_bytes` each can still follow, before allocating for them.
  bool Expect(const char* what, uint64_t count, uint64_t item_bytes) {
    if (item_bytes != 0 && count > remaining() / item_bytes) {
      return Fail(std::string(what) + " count " + std::to_string(count) + " needs " +
                  std::to_string(item_bytes) + " bytes each, but only " +
                  std::to_string(remaining()) + " bytes follow (truncated or corrupt)");
    }
    return true;
  }
  bool Fail(const std::string& message) {
    std::string where = path_;
    if (count_ > 0) {
      where += ": record " + std::to_string(record_) + " (0-based) of " + std::to_string(count_);
      if (id_name_ != nullptr)
        where += " (" + std::string(id_name_) + " " + std::to_string(id_) + ")";
    }
    where += " at byte " + std::to_string(offset_);
    status_ = DataLossError(where + ": " + message);
    return false;
  }
  bool FailInvalid(const std::string& message) {
    Fail(message);
    status_ = InvalidArgumentError(status_.message());
    return false;
  }
  // After the last record: trailing bytes mean the count or the layout is wrong.
  bool ExpectEnd() {
    count_ = 0;
    if (remaining() == 0) return true;
    return Fail(std::to_string(remaining()) + " unexpected bytes after the last record");
  }
  size_t remaining() const { return bytes_.size() - offset_; }
  size_t offset() const { return offset_; }
  const Status& status() const { return status_; }

 private:
  bool Truncated(const char* field, size_t need) {
    return Fail(std::string("truncated: ") + field + " needs " + std::to_string(need) + " bytes, " +
                std::to_string(remaining()) + " left of " + std::to_string(bytes_.size()));
  }

  const std::string& path_;
  std::string_view bytes_;
  size_t offset_ = 0;
  uint64_t record_ = 0;
  uint64_t count_ = 0;
  const char* id_name_ = nullptr;
  uint64_t id_ = 0;
  Status status_;
};

Status ReadCamerasBinary(const std::string& path, Reconstruction* reconstruction) {
  CPFLOC_ASSIGN_OR_RETURN(const FileContents contents, FileContents::Read(path));
  RecordReader reader(path, contents.view());
  uint64_t count = 0;
  if (!reader.Read("camera count", &count) || !reader.Expect("camera", count, 24))
    return reader.status();
  for (uint64_t index = 0; index < count; ++index) {
    reader.BeginRecord(index, count);
    Camera camera;
    int32_t model_id = 0;
    if (!reader.Read("CAMERA_ID", &camera.camera_id)) return reader.status();
    reader.SetRecordId("camera_id", camera.camera_id);
    if (!reader.Read("MODEL", &model_id) || !reader.Read("WIDTH", &camera.width) ||
        !reader.Read("HEIGHT", &camera.height)) {
      return reader.status();
    }
    auto model = CameraModelFromId(model_id);
    if (!model.ok()) {
      reader.FailInvalid(model.status().message());
      return reader.status();
    }
    camera.model = *model;
    camera.params.resize(static_cast<size_t>(CameraModelNumParams(camera.model)));
    for (double& param : camera.params) {
      if (!reader.Read("PARAMS", &param)) return reader.status();
      if (!std::isfinite(param)) {
        reader.FailInvalid("non-finite camera parameter");
        return reader.status();
      }
    }
    const uint32_t camera_id = camera.camera_id;
    if (!reconstruction->cameras.emplace(camera_id, std::move(camera)).second) {
      reader.FailInvalid("duplicate camera_id " + std::to_string(camera_id));
      return reader.status();
    }
  }
  reader.ExpectEnd();
  return reader.status();
}

// `records` receives each image's record index, for errors found after all points are read.
Status ReadImagesBinary(const std::string& path, Reconstruction* reconstruction,
                        std::unordered_map<uint32_t, uint64_t>* records) {
  CPFLOC_ASSIGN_OR_RETURN(const FileContents contents, FileContents::Read(path));
  auto progress = internal::ProgressForFile("reading " + path + " (bytes)", contents.view().size());
  RecordReader reader(path, contents.view());
  uint64_t count = 0;
  // Smallest image record: 4 + 7 * 8 + 4 + 1 (empty name) + 8 bytes.
  if (!reader.Read("image count", &count) || !reader.Expect("image", count, 73))
    return reader.status();
  std::unordered_set<std::string> names;
  for (uint64_t index = 0; index < count; ++index) {
    reader.BeginRecord(index, count);
    Image image;
    double q[4] = {0, 0, 0, 0};
    Eigen::Vector3d& t = image.cam_from_world_translation;
    if (!reader.Read("IMAGE_ID", &image.image_id)) return reader.status();
    reader.SetRecordId("image_id", image.image_id);
    if (!reader.Read("QW", &q[0]) || !reader.Read("QX", &q[1]) || !reader.Read("QY", &q[2]) ||
        !reader.Read("QZ", &q[3]) || !reader.Read("TX", &t.x()) || !reader.Read("TY", &t.y()) ||
        !reader.Read("TZ", &t.z()) || !reader.Read("CAMERA_ID", &image.camera_id) ||
        !reader.ReadName(&image.name)) {
      return reader.status();
    }
    image.cam_from_world_rotation = Eigen::Quaterniond(q[0], q[1], q[2], q[3]);
    for (const double value : {q[0], q[1], q[2], q[3], t.x(), t.y(), t.z()}) {
      if (!std::isfinite(value)) {
        reader.FailInvalid("non-finite pose value");
        return reader.status();
      }
    }
    if (image.name.empty()) {
      reader.FailInvalid("empty image NAME");
      return reader.status();
    }
    if (auto error = internal::CheckImageCamera(*reconstruction, image)) {
      reader.FailInvalid(*error);
      return reader.status();
    }
    uint64_t num_points2D = 0;
    if (!reader.Read("num_points2D", &num_points2D) ||
        !reader.Expect("points2D", num_points2D, 24)) {
      return reader.status();
    }
    image.points2D.resize(num_points2D);
    for (Point2D& point : image.points2D) {
      uint64_t point3D_id = 0;
      if (!reader.Read("X", &point.xy.x()) || !reader.Read("Y", &point.xy.y()) ||
          !reader.Read("POINT3D_ID", &point3D_id)) {
        return reader.status();
      }
      if (!std::isfinite(point.xy.x()) || !std::isfinite(point.xy.y())) {
        reader.FailInvalid("non-finite point2D coordinate");
        return reader.status();
      }
      if (point3D_id == kNoPoint3D) {
        point.point3D_id = -1;
      } else if (point3D_id > static_cast<uint64_t>(std::numeric_limits<int64_t>::max())) {
        reader.FailInvalid("POINT3D_ID " + std::to_string(point3D_id) + " is out of range");
        return reader.status();
      } else {
        point.point3D_id = static_cast<int64_t>(point3D_id);
      }
    }
    if (!names.insert(image.name).second) {
      reader.FailInvalid("duplicate image NAME '" + image.name + "'");
      return reader.status();
    }
    const uint32_t image_id = image.image_id;
    if (!reconstruction->images.emplace(image_id, std::move(image)).second) {
      reader.FailInvalid("duplicate image_id " + std::to_string(image_id));
      return reader.status();
    }
    (*records)[image_id] = index;
    if (progress && (index & 63) == 0) progress->Set(reader.offset());
  }
  if (progress) progress->Set(reader.offset());
  reader.ExpectEnd();
  return reader.status();
}

Status ReadPoints3DBinary(const std::string& path, internal::TrackChecker* checker,
                          Reconstruction* reconstruction) {
  CPFLOC_ASSIGN_OR_RETURN(const FileContents contents, FileContents::Read(path));
  auto progress = internal::ProgressForFile("reading " + path + " (bytes)", contents.view().size());
  RecordReader reader(path, contents.view());
  uint64_t count = 0;
  // Smallest point record: 8 + 3 * 8 + 3 + 8 + 8 bytes.
  if (!reader.Read("point count", &count) || !reader.Expect("point3D", count, 51))
    return reader.status();
  auto& points3D = reconstruction->points3D;
  for (uint64_t index = 0; index < count; ++index) {
    reader.BeginRecord(index, count);
    Point3D point;
    if (!reader.Read("POINT3D_ID", &point.point3D_id)) return reader.status();
    reader.SetRecordId("point3D_id", point.point3D_id);
    uint64_t track_length = 0;
    if (!reader.Read("X", &point.xyz.x()) || !reader.Read("Y", &point.xyz.y()) ||
        !reader.Read("Z", &point.xyz.z()) || !reader.Read("R", &point.rgb[0]) ||
        !reader.Read("G", &point.rgb[1]) || !reader.Read("B", &point.rgb[2]) ||
        !reader.Read("ERROR", &point.error) || !reader.Read("track_length", &track_length) ||
        !reader.Expect("track element", track_length, 8)) {
      return reader.status();
    }
    if (point.point3D_id > static_cast<uint64_t>(std::numeric_limits<int64_t>::max())) {
      reader.FailInvalid("POINT3D_ID exceeds the largest id a point2D can name (2^63 - 1)");
      return reader.status();
    }
    if (!point.xyz.allFinite() || !std::isfinite(point.error)) {
      reader.FailInvalid("non-finite XYZ or ERROR");
      return reader.status();
    }
    point.track.resize(track_length);
    for (TrackElement& element : point.track) {
      if (!reader.Read("IMAGE_ID", &element.image_id) ||
          !reader.Read("POINT2D_IDX", &element.point2D_idx)) {
        return reader.status();
      }
    }
    if (auto error = checker->CheckPoint(point)) {
      reader.FailInvalid(*error);
      return reader.status();
    }
    const uint64_t point3D_id = point.point3D_id;
    const size_t size_before = points3D.size();
    points3D.emplace_hint(points3D.end(), point3D_id, std::move(point));
    if (points3D.size() == size_before) {
      reader.FailInvalid("duplicate point3D_id " + std::to_string(point3D_id));
      return reader.status();
    }
    if (progress && (index & 4095) == 0) progress->Set(reader.offset());
  }
  if (progress) progress->Set(reader.offset());
  reader.ExpectEnd();
  return reader.status();
}

// Little-endian values appended to a writer's buffer.
template <typename T>
void Put(std::string* out, T value) {
  char bytes[sizeof(T)];
  std::memcpy(bytes, &value, sizeof(T));
  out->append(bytes, sizeof(T));
}

}  // namespace

StatusOr<Reconstruction> ReadReconstructionBinary(const std::string& dir) {
  const std::filesystem::path folder(dir);
  Reconstruction reconstruction;
  CPFLOC_RETURN_IF_ERROR(ReadCamerasBinary((folder / "cameras.bin").string(), &reconstruction));
  const std::string images_path = (folder / "images.bin").string();
  std::unordered_map<uint32_t, uint64_t> records;
  CPFLOC_RETURN_IF_ERROR(ReadImagesBinary(images_path, &reconstruction, &records));
  internal::TrackChecker checker(reconstruction);
  CPFLOC_RETURN_IF_ERROR(
      ReadPoints3DBinary((folder / "points3D.bin").string(), &checker, &reconstruction));
  if (auto uncovered = checker.FindUncoveredObservation(reconstruction)) {
    return InvalidArgumentError(images_path + ": record " +
                                std::to_string(records.at(uncovered->image_id)) +
                                " (0-based): " + uncovered->message);
  }
  return reconstruction;
}

Status WriteReconstructionBinary(const Reconstruction& reconstruction, const std::string& dir) {
  CPFLOC_RETURN_IF_ERROR(internal::CheckReconstructionWritable(reconstruction));
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) return FailedPreconditionError("cannot create folder '" + dir + "': " + ec.message());
  const std::filesystem::path folder(dir);

  {
    BufferedFileWriter file((folder / "cameras.bin").string());
    CPFLOC_RETURN_IF_ERROR(file.Open());
    std::string& out = file.buffer();
    Put<uint64_t>(&out, reconstruction.cameras.size());
    for (const auto& [camera_id, camera] : reconstruction.cameras) {
      Put<uint32_t>(&out, camera_id);
      Put<int32_t>(&out, static_cast<int32_t>(camera.model));
      Put<uint64_t>(&out, camera.width);
      Put<uint64_t>(&out, camera.height);
      for (const double param : camera.params) Put<double>(&out, param);
    }
    CPFLOC_RETURN_IF_ERROR(file.Close());
  }
  {
    BufferedFileWriter file((folder / "images.bin").string());
    CPFLOC_RETURN_IF_ERROR(file.Open());
    std::string& out = file.buffer();
    Put<uint64_t>(&out, reconstruction.images.size());
    for (const auto& [image_id, image] : reconstruction.images) {
      const Eigen::Quaterniond& q = image.cam_from_world_rotation;
      const Eigen::Vector3d& t = image.cam_from_world_translation;
      Put<uint32_t>(&out, image_id);
      for (const double value : {q.w(), q.x(), q.y(), q.z(), t.x(), t.y(), t.z()})
        Put<double>(&out, value);
      Put<uint32_t>(&out, image.camera_id);
      out.append(image.name);
      out.push_back('\0');
      Put<uint64_t>(&out, image.points2D.size());
      for (const Point2D& point : image.points2D) {
        Put<double>(&out, point.xy.x());
        Put<double>(&out, point.xy.y());
        Put<uint64_t>(&out,
                      point.point3D_id < 0 ? kNoPoint3D : static_cast<uint64_t>(point.point3D_id));
      }
      CPFLOC_RETURN_IF_ERROR(file.MaybeFlush());
    }
    CPFLOC_RETURN_IF_ERROR(file.Close());
  }
  {
    BufferedFileWriter file((folder / "points3D.bin").string());
    CPFLOC_RETURN_IF_ERROR(file.Open());
    std::string& out = file.buffer();
    Put<uint64_t>(&out, reconstruction.points3D.size());
    for (const auto& [point3D_id, point] : reconstruction.points3D) {
      Put<uint64_t>(&out, point3D_id);
      for (const double value : {point.xyz.x(), point.xyz.y(), point.xyz.z()})
        Put<double>(&out, value);
      for (const uint8_t channel : point.rgb) Put<uint8_t>(&out, channel);
      Put<double>(&out, point.error);
      Put<uint64_t>(&out, point.track.size());
      for (const TrackElement& element : point.track) {
        Put<uint32_t>(&out, element.image_id);
        Put<uint32_t>(&out, element.point2D_idx);
      }
      CPFLOC_RETURN_IF_ERROR(file.MaybeFlush());
    }
    CPFLOC_RETURN_IF_ERROR(file.Close());
  }
  return Status::Ok();
}

}  // namespace cpfloc::colmap
