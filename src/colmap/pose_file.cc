#include "colmap/pose_file.h"

#include <cmath>
#include <unordered_map>

#include "colmap/text_io.h"

namespace cpfloc::colmap {
namespace {
// A stored rotation must be a unit quaternion up to rounding of the printed digits; anything
// further off is a different kind of file (e.g. a camera-centre list), not rounding.
constexpr double kUnitNormTolerance = 1e-3;
}  // namespace

StatusOr<std::vector<NamedPose>> ReadPoseFile(const std::string& path) {
  CPFLOC_ASSIGN_OR_RETURN(const internal::FileContents contents,
                          internal::FileContents::Read(path));
  std::vector<NamedPose> poses;
  std::unordered_map<std::string, size_t> first_line_of;
  internal::LineCursor lines(contents.view());
  std::string_view line;
  while (lines.Next(&line)) {
    if (internal::IsBlankOrComment(line)) continue;
    internal::FieldReader fields(path, lines.line_number(), line);
    std::string_view name;
    double qw = 0, qx = 0, qy = 0, qz = 0;
    NamedPose pose;
    Eigen::Vector3d& t = pose.cam_from_world_translation;
    if (!fields.Token("NAME", &name) || !fields.Double("QW", &qw) || !fields.Double("QX", &qx) ||
        !fields.Double("QY", &qy) || !fields.Double("QZ", &qz) || !fields.Double("TX", &t.x()) ||
        !fields.Double("TY", &t.y()) || !fields.Double("TZ", &t.z())) {
      return fields.status();
    }
    if (const size_t extra = fields.tokens().CountRemaining(); extra > 0) {
      return fields.Error(std::to_string(extra) +
                          " values after TZ (expected: name qw qx qy qz tx ty tz)");
    }
    pose.name = std::string(name);
    pose.cam_from_world_rotation = Eigen::Quaterniond(qw, qx, qy, qz);
    const double norm = std::sqrt(qw * qw + qx * qx + qy * qy + qz * qz);
    if (std::abs(norm - 1.0) > kUnitNormTolerance) {
      return fields.Error("quaternion of '" + pose.name + "' has norm " + std::to_string(norm) +
                          ", not 1 (tolerance " + std::to_string(kUnitNormTolerance) + ")");
    }
    const auto [it, inserted] = first_line_of.emplace(pose.name, lines.line_number());
    if (!inserted) {
      return fields.Error("duplicate name '" + pose.name + "' (first on line " +
                          std::to_string(it->second) + ")");
    }
    poses.push_back(std::move(pose));
  }
  return poses;
}

Status WritePoseFile(const std::vector<NamedPose>& poses, const std::string& path) {
  internal::BufferedFileWriter file(path);
  CPFLOC_RETURN_IF_ERROR(file.Open());
  std::string& out = file.buffer();
  for (const NamedPose& pose : poses) {
    if (pose.name.empty() || pose.name.find_first_of(" \t\r\n") != std::string::npos) {
      return InvalidArgumentError("pose file '" + path + "': name " + internal::Quote(pose.name) +
                                  " is empty or holds whitespace");
    }
    const Eigen::Quaterniond& q = pose.cam_from_world_rotation;
    const Eigen::Vector3d& t = pose.cam_from_world_translation;
    out += pose.name;
    // Shortest round-trip form: as exact as %.17g, without its noise digits.
    for (const double value : {q.w(), q.x(), q.y(), q.z(), t.x(), t.y(), t.z()}) {
      out += ' ';
      internal::AppendDouble(&out, value);
    }
    out += '\n';
  }
  return file.Close();
}

}  // namespace cpfloc::colmap
