#include "importers/nvm_importer.h"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

namespace cpfloc::importers {
namespace {

// Non-blank lines of the file with their numbers.
class LineReader {
 public:
  LineReader(std::istream& in, std::string path) : in_(in), path_(std::move(path)) {}
  bool Next(std::istringstream* tokens) {
    std::string text;
    while (std::getline(in_, text)) {
      ++line_number_;
      if (text.find_first_not_of(" \t\r") == std::string::npos) continue;
      tokens->clear();
      tokens->str(text);
      return true;
    }
    return false;
  }
  Status Error(const std::string& message) const {
    return InvalidArgumentError(path_ + ":" + std::to_string(line_number_) + ": " + message);
  }

 private:
  std::istream& in_;
  std::string path_;
  size_t line_number_ = 0;
};

}  // namespace

StatusOr<NvmScene> ReadNvm(const std::string& nvm_path, const std::string& base_dir_in) {
  std::ifstream file(nvm_path);
  if (!file) return NotFoundError("cannot open NVM file '" + nvm_path + "'");
  const std::string base_dir =
      base_dir_in.empty() ? std::filesystem::path(nvm_path).parent_path().string() : base_dir_in;
  LineReader lines(file, nvm_path);
  std::istringstream tokens;
  std::string word;
  if (!lines.Next(&tokens) || !(tokens >> word) || word != "NVM_V3") {
    return lines.Error("not an NVM_V3 file (the first line must start with NVM_V3)");
  }
  long long num_cameras = 0;
  if (!lines.Next(&tokens) || !(tokens >> num_cameras) || num_cameras < 0 || num_cameras > 10'000'000) {
    return lines.Error("missing or malformed camera count");
  }
  NvmScene scene;
  for (long long c = 0; c < num_cameras; ++c) {
    std::string name;
    double f, qw, qx, qy, qz, cx, cy, cz, r;
    if (!lines.Next(&tokens) || !(tokens >> name >> f >> qw >> qx >> qy >> qz >> cx >> cy >> cz >> r)) {
      return lines.Error("camera " + std::to_string(c) +
                         ": expected 'file focal qw qx qy qz cx cy cz radial 0'");
    }
    for (double v : {f, qw, qx, qy, qz, cx, cy, cz, r}) {
      if (!std::isfinite(v)) return lines.Error("camera " + std::to_string(c) + ": non-finite value");
    }
    const double norm = std::sqrt(qw * qw + qx * qx + qy * qy + qz * qz);
    if (!(f > 0) || std::abs(norm - 1.0) > 1e-3) {
      return lines.Error("camera " + std::to_string(c) + ": focal " + std::to_string(f) +
                         " must be > 0 and the quaternion unit length (norm " + std::to_string(norm) + ")");
    }
    SourceImage image;
    image.name = name;
    image.registered = true;
    image.camera_model = colmap::CameraModelId::kSimpleRadial;
    image.focal = f;
    image.distortion = {-r * f * f};
    image.cam_from_world_rotation = Eigen::Quaterniond(qw, qx, qy, qz).normalized();
    image.cam_from_world_translation = -(image.cam_from_world_rotation * Eigen::Vector3d(cx, cy, cz));
    const std::string key_path = (std::filesystem::path(base_dir) / KeyFileFor(name)).string();
    CPFLOC_ASSIGN_OR_RETURN(image.keys, ReadLoweKeyFile(key_path));
    scene.images.push_back(std::move(image));
  }
  long long num_points = 0;
  if (!lines.Next(&tokens) || !(tokens >> num_points) || num_points < 0 || num_points > 100'000'000) {
    return lines.Error("missing or malformed point count");
  }
  for (long long p = 0; p < num_points; ++p) {
    SourcePoint point;
    int rgb[3];
    long long n = 0;
    if (!lines.Next(&tokens) || !(tokens >> point.xyz.x() >> point.xyz.y() >> point.xyz.z() >>
                                  rgb[0] >> rgb[1] >> rgb[2] >> n) ||
        !point.xyz.allFinite() || n < 0 || n > num_cameras) {
      return lines.Error("point " + std::to_string(p) + ": expected 'x y z r g b n measurements'");
    }
    for (int k = 0; k < 3; ++k) point.rgb[k] = static_cast<uint8_t>(std::clamp(rgb[k], 0, 255));
    for (long long m = 0; m < n; ++m) {
      long long image, feature;
      double mx, my;
      if (!(tokens >> image >> feature >> mx >> my) || !std::isfinite(mx) || !std::isfinite(my)) {
        return lines.Error("point " + std::to_string(p) + ": measurement " + std::to_string(m) +
                           " missing or malformed (image feature x y)");
      }
      if (image < 0 || image >= num_cameras || feature < 0 || feature > UINT32_MAX) {
        return lines.Error("point " + std::to_string(p) + ": measurement names image " +
                           std::to_string(image) + " feature " + std::to_string(feature));
      }
      point.track.push_back({static_cast<uint32_t>(image), static_cast<uint32_t>(feature), {mx, my}});
    }
    scene.points.push_back(std::move(point));
  }
  return scene;
}

StatusOr<ImportReport> ImportNvm(const std::string& nvm_path, const std::string& out_dir) {
  CPFLOC_ASSIGN_OR_RETURN(const NvmScene scene, ReadNvm(nvm_path));
  return WriteImportedScene(scene.images, scene.points, nvm_path, out_dir);
}

}  // namespace cpfloc::importers
