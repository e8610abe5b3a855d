#include "importers/bundler_importer.h"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

namespace cpfloc::importers {
namespace {

// Reads whitespace-separated numbers across lines, tracking the line for errors.
class NumberReader {
 public:
  NumberReader(std::istream& in, std::string path) : in_(in), path_(std::move(path)) {}
  template <typename T>
  bool Read(T* value, const char* what) {
    while (!(line_ >> *value)) {
      if (!line_.eof()) return Error(what);
      std::string text;
      if (!std::getline(in_, text)) return Error(what);
      ++line_number_;
      line_.clear();
      line_.str(text);
    }
    if constexpr (std::is_floating_point_v<T>) {
      if (!std::isfinite(*value)) return Error(what);
    }
    return true;
  }
  // Skips the rest of the current line and reads the next one whole.
  bool NextLine(std::string* text) {
    if (!std::getline(in_, *text)) return false;
    ++line_number_;
    return true;
  }
  const Status& status() const { return status_; }
  size_t line_number() const { return line_number_; }

 private:
  bool Error(const char* what) {
    status_ = InvalidArgumentError(path_ + ":" + std::to_string(line_number_) + ": missing or malformed " + what);
    return false;
  }
  std::istream& in_;
  std::string path_;
  std::istringstream line_;
  size_t line_number_ = 0;
  Status status_;
};

}  // namespace

StatusOr<BundlerScene> ReadBundler(const std::string& bundle_path, const std::string& list_path,
                                   const std::string& base_dir) {
  std::ifstream list(list_path);
  if (!list) return NotFoundError("cannot open Bundler list '" + list_path + "'");
  std::vector<std::string> names;
  std::string line;
  while (std::getline(list, line)) {
    std::istringstream tokens(line);
    std::string name;
    if (tokens >> name) names.push_back(name);
  }

  std::ifstream bundle(bundle_path);
  if (!bundle) return NotFoundError("cannot open Bundler file '" + bundle_path + "'");
  NumberReader reader(bundle, bundle_path);
  if (!reader.NextLine(&line) || line.rfind("# Bundle file v0.3", 0) != 0) {
    return InvalidArgumentError(bundle_path + ":1: not a Bundler v0.3 file (expected '# Bundle file v0.3')");
  }
  long long num_cameras = 0, num_points = 0;
  if (!reader.Read(&num_cameras, "camera count") || !reader.Read(&num_points, "point count")) {
    return reader.status();
  }
  if (num_cameras < 0 || num_points < 0 || num_cameras > 10'000'000 || num_points > 100'000'000) {
    return InvalidArgumentError(bundle_path + ": counts " + std::to_string(num_cameras) + " cameras, " +
                                std::to_string(num_points) + " points are out of range");
  }
  if (static_cast<size_t>(num_cameras) != names.size()) {
    return InvalidArgumentError(bundle_path + " has " + std::to_string(num_cameras) +
                                " cameras but " + list_path + " lists " + std::to_string(names.size()) +
                                " images");
  }
  BundlerScene scene;
  const Eigen::Matrix3d flip = Eigen::Vector3d(1, -1, -1).asDiagonal();
  for (long long c = 0; c < num_cameras; ++c) {
    double f, k1, k2;
    Eigen::Matrix3d R;
    Eigen::Vector3d t;
    if (!reader.Read(&f, "focal") || !reader.Read(&k1, "k1") || !reader.Read(&k2, "k2")) return reader.status();
    for (int r = 0; r < 3; ++r) {
      for (int k = 0; k < 3; ++k) {
        if (!reader.Read(&R(r, k), "rotation")) return reader.status();
      }
    }
    for (int k = 0; k < 3; ++k) {
      if (!reader.Read(&t[k], "translation")) return reader.status();
    }
    SourceImage image;
    image.name = names[c];
    image.registered = f > 0;
    image.camera_model = colmap::CameraModelId::kRadial;
    image.focal = f;
    image.distortion = {k1, k2};
    if (image.registered) {
      const Eigen::Matrix3d rotation = flip * R;
      if (std::abs(rotation.determinant() - 1.0) > 1e-3 ||
          !(rotation * rotation.transpose()).isApprox(Eigen::Matrix3d::Identity(), 1e-3)) {
        return InvalidArgumentError(bundle_path + ":" + std::to_string(reader.line_number()) +
                                    ": camera " + std::to_string(c) + " has a rotation that is not orthonormal");
      }
      image.cam_from_world_rotation = Eigen::Quaterniond(rotation).normalized();
      image.cam_from_world_translation = flip * t;
      const std::string key_path = (std::filesystem::path(base_dir) / KeyFileFor(names[c])).string();
      CPFLOC_ASSIGN_OR_RETURN(image.keys, ReadLoweKeyFile(key_path));
    }
    scene.images.push_back(std::move(image));
  }
  for (long long p = 0; p < num_points; ++p) {
    SourcePoint point;
    int rgb[3];
    long long views = 0;
    for (int k = 0; k < 3; ++k) {
      if (!reader.Read(&point.xyz[k], "point position")) return reader.status();
    }
    for (int k = 0; k < 3; ++k) {
      if (!reader.Read(&rgb[k], "point colour")) return reader.status();
      point.rgb[k] = static_cast<uint8_t>(std::clamp(rgb[k], 0, 255));
    }
    if (!reader.Read(&views, "view count")) return reader.status();
    if (views < 0 || views > num_cameras) {
      return InvalidArgumentError(bundle_path + ":" + std::to_string(reader.line_number()) + ": point " +
                                  std::to_string(p) + " has view count " + std::to_string(views));
    }
    for (long long v = 0; v < views; ++v) {
      long long camera, key;
      double x, y;
      if (!reader.Read(&camera, "view camera") || !reader.Read(&key, "view key") ||
          !reader.Read(&x, "view x") || !reader.Read(&y, "view y")) {
        return reader.status();
      }
      if (camera < 0 || camera >= num_cameras || key < 0 || key > UINT32_MAX) {
        return InvalidArgumentError(bundle_path + ":" + std::to_string(reader.line_number()) +
                                    ": point " + std::to_string(p) + " names camera " +
                                    std::to_string(camera) + " key " + std::to_string(key));
      }
      // Bundler measures from the image centre with y up.
      point.track.push_back({static_cast<uint32_t>(camera), static_cast<uint32_t>(key), {x, -y}});
    }
    scene.points.push_back(std::move(point));
  }
  return scene;
}

StatusOr<ImportReport> ImportBundler(const std::string& dir, const std::string& out_dir) {
  std::string bundle = dir + "/bundle.out";
  if (!std::filesystem::exists(bundle)) bundle = dir + "/bundle/bundle.out";
  CPFLOC_ASSIGN_OR_RETURN(const BundlerScene scene, ReadBundler(bundle, dir + "/list.txt", dir));
  return WriteImportedScene(scene.images, scene.points, bundle, out_dir);
}

}  // namespace cpfloc::importers
