// COLMAP's text model: cameras.txt, images.txt (two lines per image; the second, POINTS2D, may be
// empty) and points3D.txt. '#' comment lines and blank lines are skipped, except that the line
// after an image's first line is always its POINTS2D line, as in COLMAP's own reader.
#include <filesystem>
#include <limits>
#include <optional>
#include <unordered_map>
#include <unordered_set>

#include "colmap/reconstruction_checks.h"
#include "colmap/reconstruction_io.h"
#include "colmap/text_io.h"
#include "util/progress.h"

namespace cpfloc::colmap {
namespace {

using internal::AppendDouble;
using internal::AppendInteger;
using internal::AtLine;
using internal::BufferedFileWriter;
using internal::FieldReader;
using internal::FileContents;
using internal::IsBlankOrComment;
using internal::LineCursor;
using internal::Quote;

Status ReadCamerasText(const std::string& path, Reconstruction* reconstruction) {
  CPFLOC_ASSIGN_OR_RETURN(const FileContents contents, FileContents::Read(path));
  LineCursor lines(contents.view());
  std::string_view line;
  while (lines.Next(&line)) {
    if (IsBlankOrComment(line)) continue;
    FieldReader fields(path, lines.line_number(), line);
    Camera camera;
    std::string_view model_name;
    if (!fields.Integer("CAMERA_ID", &camera.camera_id) || !fields.Token("MODEL", &model_name) ||
        !fields.Integer("WIDTH", &camera.width) || !fields.Integer("HEIGHT", &camera.height)) {
      return fields.status();
    }
    auto model = CameraModelFromName(std::string(model_name));
    if (!model.ok()) return fields.Error(model.status().message());
    camera.model = *model;
    const size_t expected = static_cast<size_t>(CameraModelNumParams(camera.model));
    const size_t found = fields.tokens().CountRemaining();
    if (found != expected) {
      return fields.Error("camera " + std::to_string(camera.camera_id) + ": model " +
                          std::string(model_name) + " has " + std::to_string(expected) +
                          " params, the line has " + std::to_string(found));
    }
    camera.params.resize(expected);
    for (double& param : camera.params) {
      if (!fields.Double("PARAMS[]", &param)) return fields.status();
    }
    const uint32_t camera_id = camera.camera_id;
    if (!reconstruction->cameras.emplace(camera_id, std::move(camera)).second) {
      return fields.Error("duplicate CAMERA_ID " + std::to_string(camera_id));
    }
  }
  return Status::Ok();
}

// Fills reconstruction->images; `points2D_lines` receives each image's POINTS2D line number.
Status ReadImagesText(const std::string& path, Reconstruction* reconstruction,
                      std::unordered_map<uint32_t, size_t>* points2D_lines) {
  CPFLOC_ASSIGN_OR_RETURN(const FileContents contents, FileContents::Read(path));
  auto progress = internal::ProgressForFile("reading " + path + " (bytes)", contents.view().size());
  std::unordered_set<std::string> names;
  LineCursor lines(contents.view());
  std::string_view line;
  while (lines.Next(&line)) {
    if (IsBlankOrComment(line)) continue;
    const size_t first_line = lines.line_number();
    FieldReader fields(path, first_line, line);
    Image image;
    double qw = 0, qx = 0, qy = 0, qz = 0;
    Eigen::Vector3d& t = image.cam_from_world_translation;
    if (!fields.Integer("IMAGE_ID", &image.image_id) || !fields.Double("QW", &qw) ||
        !fields.Double("QX", &qx) || !fields.Double("QY", &qy) || !fields.Double("QZ", &qz) ||
        !fields.Double("TX", &t.x()) || !fields.Double("TY", &t.y()) ||
        !fields.Double("TZ", &t.z()) || !fields.Integer("CAMERA_ID", &image.camera_id)) {
      return fields.status();
    }
    image.cam_from_world_rotation = Eigen::Quaterniond(qw, qx, qy, qz);
    image.name = std::string(fields.tokens().Rest());
    if (image.name.empty())
      return fields.Error("missing NAME of image " + std::to_string(image.image_id));
    if (auto error = internal::CheckImageCamera(*reconstruction, image))
      return fields.Error(*error);

    std::string_view points_line;
    if (!lines.Next(&points_line)) {
      return fields.Error("image " + std::to_string(image.image_id) +
                          ": the file ends before its POINTS2D line (truncated?)");
    }
    FieldReader points(path, lines.line_number(), points_line);
    // Parsed without counting first: these lines hold thousands of values each. A typical
    // length per value bounds the reserve.
    image.points2D.reserve(points_line.size() / 24 + 1);
    const auto not_triples = [&](size_t extra) {
      return points.Error("POINTS2D of image " + std::to_string(image.image_id) + " has " +
                          std::to_string(3 * (image.points2D.size() - 1) + extra) +
                          " values, not a multiple of 3 (X Y POINT3D_ID)");
    };
    while (points.tokens().HasMore()) {
      Point2D& point = image.points2D.emplace_back();
      if (!points.Double("X", &point.xy.x())) return points.status();
      if (!points.tokens().HasMore()) return not_triples(1);
      if (!points.Double("Y", &point.xy.y())) return points.status();
      if (!points.tokens().HasMore()) return not_triples(2);
      if (!points.Integer("POINT3D_ID", &point.point3D_id)) return points.status();
      if (point.point3D_id < -1) {
        return points.Error("POINT3D_ID " + std::to_string(point.point3D_id) +
                            " is negative (-1 marks an untriangulated point2D)");
      }
    }
    image.points2D.shrink_to_fit();
    if (!names.insert(image.name).second)
      return fields.Error("duplicate image NAME '" + image.name + "'");
    const uint32_t image_id = image.image_id;
    if (!reconstruction->images.emplace(image_id, std::move(image)).second) {
      return fields.Error("duplicate IMAGE_ID " + std::to_string(image_id));
    }
    (*points2D_lines)[image_id] = lines.line_number();
    if (progress && (reconstruction->images.size() & 63) == 0) progress->Set(lines.offset());
  }
  if (progress) progress->Set(contents.view().size());
  return Status::Ok();
}

Status ReadPoints3DText(const std::string& path, internal::TrackChecker* checker,
                        Reconstruction* reconstruction) {
  CPFLOC_ASSIGN_OR_RETURN(const FileContents contents, FileContents::Read(path));
  auto progress = internal::ProgressForFile("reading " + path + " (bytes)", contents.view().size());
  LineCursor lines(contents.view());
  std::string_view line;
  auto& points3D = reconstruction->points3D;
  while (lines.Next(&line)) {
    if (IsBlankOrComment(line)) continue;
    FieldReader fields(path, lines.line_number(), line);
    Point3D point;
    if (!fields.Integer("POINT3D_ID", &point.point3D_id) || !fields.Double("X", &point.xyz.x()) ||
        !fields.Double("Y", &point.xyz.y()) || !fields.Double("Z", &point.xyz.z()) ||
        !fields.Integer("R", &point.rgb[0]) || !fields.Integer("G", &point.rgb[1]) ||
        !fields.Integer("B", &point.rgb[2]) || !fields.Double("ERROR", &point.error)) {
      return fields.status();
    }
    if (point.point3D_id > static_cast<uint64_t>(std::numeric_limits<int64_t>::max())) {
      return fields.Error("POINT3D_ID " + std::to_string(point.point3D_id) +
                          " exceeds the largest id a point2D can name (2^63 - 1)");
    }
    const size_t num_tokens = fields.tokens().CountRemaining();
    if (num_tokens % 2 != 0) {
      return fields.Error("TRACK of point3D " + std::to_string(point.point3D_id) + " has " +
                          std::to_string(num_tokens) + " values, not pairs (IMAGE_ID POINT2D_IDX)");
    }
    point.track.resize(num_tokens / 2);
    for (TrackElement& element : point.track) {
      if (!fields.Integer("IMAGE_ID", &element.image_id) ||
          !fields.Integer("POINT2D_IDX", &element.point2D_idx)) {
        return fields.status();
      }
    }
    if (auto error = checker->CheckPoint(point)) return fields.Error(*error);
    const uint64_t point3D_id = point.point3D_id;
    const size_t size_before = points3D.size();
    points3D.emplace_hint(points3D.end(), point3D_id, std::move(point));
    if (points3D.size() == size_before) {
      return fields.Error("duplicate POINT3D_ID " + std::to_string(point3D_id));
    }
    if (progress && (points3D.size() & 4095) == 0) progress->Set(lines.offset());
  }
  if (progress) progress->Set(contents.view().size());
  return Status::Ok();
}

double MeanObservationsPerImage(const Reconstruction& reconstruction, size_t* num_observations) {
  size_t total = 0;
  for (const auto& [id, point] : reconstruction.points3D) total += point.track.size();
  *num_observations = total;
  return reconstruction.images.empty() ? 0.0
                                       : static_cast<double>(total) / reconstruction.images.size();
}

}  // namespace

StatusOr<Reconstruction> ReadReconstructionText(const std::string& dir) {
  const std::filesystem::path folder(dir);
  Reconstruction reconstruction;
  CPFLOC_RETURN_IF_ERROR(ReadCamerasText((folder / "cameras.txt").string(), &reconstruction));
  const std::string images_path = (folder / "images.txt").string();
  std::unordered_map<uint32_t, size_t> points2D_lines;
  CPFLOC_RETURN_IF_ERROR(ReadImagesText(images_path, &reconstruction, &points2D_lines));
  internal::TrackChecker checker(reconstruction);
  CPFLOC_RETURN_IF_ERROR(
      ReadPoints3DText((folder / "points3D.txt").string(), &checker, &reconstruction));
  if (auto uncovered = checker.FindUncoveredObservation(reconstruction)) {
    return InvalidArgumentError(
        AtLine(images_path, points2D_lines.at(uncovered->image_id), uncovered->message));
  }
  return reconstruction;
}

Status WriteReconstructionText(const Reconstruction& reconstruction, const std::string& dir) {
  CPFLOC_RETURN_IF_ERROR(internal::CheckReconstructionWritable(reconstruction));
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) return FailedPreconditionError("cannot create folder '" + dir + "': " + ec.message());
  const std::filesystem::path folder(dir);

  {
    BufferedFileWriter file((folder / "cameras.txt").string());
    CPFLOC_RETURN_IF_ERROR(file.Open());
    std::string& out = file.buffer();
    out += "# Camera list with one line of data per camera:\n";
    out += "#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]\n";
    out += "# Number of cameras: " + std::to_string(reconstruction.cameras.size()) + "\n";
    for (const auto& [camera_id, camera] : reconstruction.cameras) {
      AppendInteger(&out, camera_id);
      out += ' ';
      out += CameraModelName(camera.model);
      out += ' ';
      AppendInteger(&out, camera.width);
      out += ' ';
      AppendInteger(&out, camera.height);
      for (const double param : camera.params) {
        out += ' ';
        AppendDouble(&out, param);
      }
      out += '\n';
    }
    CPFLOC_RETURN_IF_ERROR(file.Close());
  }

  size_t num_observations = 0;
  const double mean_observations = MeanObservationsPerImage(reconstruction, &num_observations);
  {
    BufferedFileWriter file((folder / "images.txt").string());
    CPFLOC_RETURN_IF_ERROR(file.Open());
    std::string& out = file.buffer();
    out += "# Image list with two lines of data per image:\n";
    out += "#   IMAGE_ID, QW, QX, QY, QZ, TX, TY, TZ, CAMERA_ID, NAME\n";
    out += "#   POINTS2D[] as (X, Y, POINT3D_ID)\n";
    out += "# Number of images: " + std::to_string(reconstruction.images.size()) +
           ", mean observations per image: ";
    AppendDouble(&out, mean_observations);
    out += '\n';
    for (const auto& [image_id, image] : reconstruction.images) {
      const Eigen::Quaterniond& q = image.cam_from_world_rotation;
      const Eigen::Vector3d& t = image.cam_from_world_translation;
      AppendInteger(&out, image_id);
      for (const double value : {q.w(), q.x(), q.y(), q.z(), t.x(), t.y(), t.z()}) {
        out += ' ';
        AppendDouble(&out, value);
      }
      out += ' ';
      AppendInteger(&out, image.camera_id);
      out += ' ';
      out += image.name;
      out += '\n';
      bool first = true;
      for (const Point2D& point : image.points2D) {
        if (!first) out += ' ';
        first = false;
        AppendDouble(&out, point.xy.x());
        out += ' ';
        AppendDouble(&out, point.xy.y());
        out += ' ';
        AppendInteger(&out, point.point3D_id < 0 ? int64_t{-1} : point.point3D_id);
      }
      out += '\n';
      CPFLOC_RETURN_IF_ERROR(file.MaybeFlush());
    }
    CPFLOC_RETURN_IF_ERROR(file.Close());
  }

  {
    BufferedFileWriter file((folder / "points3D.txt").string());
    CPFLOC_RETURN_IF_ERROR(file.Open());
    std::string& out = file.buffer();
    const size_t num_points = reconstruction.points3D.size();
    out += "# 3D point list with one line of data per point:\n";
    out += "#   POINT3D_ID, X, Y, Z, R, G, B, ERROR, TRACK[] as (IMAGE_ID, POINT2D_IDX)\n";
    out += "# Number of points: " + std::to_string(num_points) + ", mean track length: ";
    AppendDouble(&out, num_points == 0 ? 0.0 : static_cast<double>(num_observations) / num_points);
    out += '\n';
    for (const auto& [point3D_id, point] : reconstruction.points3D) {
      AppendInteger(&out, point3D_id);
      for (const double value : {point.xyz.x(), point.xyz.y(), point.xyz.z()}) {
        out += ' ';
        AppendDouble(&out, value);
      }
      for (const uint8_t channel : point.rgb) {
        out += ' ';
        AppendInteger(&out, static_cast<unsigned>(channel));
      }
      out += ' ';
      AppendDouble(&out, point.error);
      for (const TrackElement& element : point.track) {
        out += ' ';
        AppendInteger(&out, element.image_id);
        out += ' ';
        AppendInteger(&out, element.point2D_idx);
      }
      out += '\n';
      CPFLOC_RETURN_IF_ERROR(file.MaybeFlush());
    }
    CPFLOC_RETURN_IF_ERROR(file.Close());
  }
  return Status::Ok();
}

}  // namespace cpfloc::colmap
