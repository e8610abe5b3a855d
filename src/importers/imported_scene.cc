#include "importers/imported_scene.h"

#include <cmath>
#include <filesystem>

#include "colmap/database.h"
#include "colmap/reconstruction_io.h"

namespace cpfloc::importers {

std::string KeyFileFor(const std::string& image_path) {
  std::filesystem::path path(image_path);
  path.replace_extension(".key");
  return path.string();
}

StatusOr<ImportReport> WriteImportedScene(const std::vector<SourceImage>& images,
                                          const std::vector<SourcePoint>& points,
                                          const std::string& source, const std::string& out_dir) {
  ImportReport report;
  report.num_images = images.size();
  // Principal point per image from its observations.
  std::vector<Eigen::Vector2d> centre_sum(images.size(), Eigen::Vector2d::Zero());
  std::vector<size_t> centre_count(images.size(), 0);
  for (size_t p = 0; p < points.size(); ++p) {
    for (const SourceObservation& o : points[p].track) {
      if (o.image >= images.size()) {
        return InvalidArgumentError(source + ": point " + std::to_string(p) + " names image " +
                                    std::to_string(o.image) + " of " + std::to_string(images.size()));
      }
      const SourceImage& image = images[o.image];
      if (!image.registered) continue;
      if (o.key >= image.keys.size()) {
        return InvalidArgumentError(source + ": point " + std::to_string(p) + " names keypoint " +
                                    std::to_string(o.key) + " of image '" + image.name +
                                    "', whose key file has " + std::to_string(image.keys.size()));
      }
      const Eigen::Vector2d key(image.keys.xy[2 * o.key], image.keys.xy[2 * o.key + 1]);
      centre_sum[o.image] += key - o.centred;
      ++centre_count[o.image];
    }
  }

  colmap::Reconstruction reconstruction;
  std::vector<uint32_t> image_id(images.size(), 0);
  for (size_t i = 0; i < images.size(); ++i) {
    const SourceImage& source_image = images[i];
    if (!source_image.registered) continue;
    if (source_image.keys.size() == 0) {
      return InvalidArgumentError(source + ": registered image '" + source_image.name +
                                  "' has no keypoints");
    }
    Eigen::Vector2d centre;
    if (centre_count[i] > 0) {
      centre = centre_sum[i] / static_cast<double>(centre_count[i]);
    } else {
      // No observation: the middle of the keypoints' extent.
      Eigen::Vector2d high = Eigen::Vector2d::Zero();
      for (size_t k = 0; k < source_image.keys.size(); ++k) {
        high = high.cwiseMax(Eigen::Vector2d(source_image.keys.xy[2 * k], source_image.keys.xy[2 * k + 1]));
      }
      centre = 0.5 * high;
    }
    const uint32_t id = static_cast<uint32_t>(i + 1);
    image_id[i] = id;
    colmap::Camera camera;
    camera.camera_id = id;
    camera.model = source_image.camera_model;
    camera.width = static_cast<uint64_t>(std::max(1.0, std::ceil(2.0 * centre.x() - 1e-6)));
    camera.height = static_cast<uint64_t>(std::max(1.0, std::ceil(2.0 * centre.y() - 1e-6)));
    camera.params = {source_image.focal, centre.x(), centre.y()};
    camera.params.insert(camera.params.end(), source_image.distortion.begin(), source_image.distortion.end());
    reconstruction.cameras[id] = camera;
    colmap::Image image;
    image.image_id = id;
    image.name = source_image.name;
    image.camera_id = id;
    image.cam_from_world_rotation = source_image.cam_from_world_rotation.normalized();
    image.cam_from_world_translation = source_image.cam_from_world_translation;
    image.points2D.resize(source_image.keys.size());
    for (size_t k = 0; k < source_image.keys.size(); ++k) {
      image.points2D[k].xy = Eigen::Vector2d(source_image.keys.xy[2 * k], source_image.keys.xy[2 * k + 1]);
    }
    reconstruction.images[id] = std::move(image);
    ++report.num_registered;
  }
  uint64_t next_point_id = 1;
  for (const SourcePoint& source_point : points) {
    colmap::Point3D point;
    point.point3D_id = next_point_id;
    point.xyz = source_point.xyz;
    point.rgb = source_point.rgb;
    for (const SourceObservation& o : source_point.track) {
      if (!images[o.image].registered) {
        ++report.num_dropped_observations;
        continue;
      }
      colmap::Point2D& point2d = reconstruction.images[image_id[o.image]].points2D[o.key];
      if (point2d.point3D_id != -1) {  // a keypoint in two tracks: keep the first
        ++report.num_dropped_observations;
        continue;
      }
      point2d.point3D_id = static_cast<int64_t>(next_point_id);
      point.track.push_back({image_id[o.image], o.key});
    }
    if (point.track.empty()) continue;
    report.num_observations += point.track.size();
    reconstruction.points3D[next_point_id] = std::move(point);
    ++next_point_id;
  }
  report.num_points = reconstruction.points3D.size();

  std::error_code ec;
  std::filesystem::create_directories(out_dir, ec);
  if (ec) return FailedPreconditionError("cannot create '" + out_dir + "': " + ec.message());
  CPFLOC_RETURN_IF_ERROR(colmap::WriteReconstructionText(reconstruction, out_dir));
  CPFLOC_ASSIGN_OR_RETURN(auto database, colmap::FeatureDatabase::Create(out_dir + "/database.db"));
  CPFLOC_RETURN_IF_ERROR(database->BeginTransaction());
  for (size_t i = 0; i < images.size(); ++i) {
    if (!images[i].registered) continue;
    const uint32_t id = image_id[i];
    CPFLOC_RETURN_IF_ERROR(database->WriteCamera(reconstruction.cameras[id]));
    CPFLOC_RETURN_IF_ERROR(database->WriteImage({id, images[i].name, id}));
    const LoweKeypoints& keys = images[i].keys;
    colmap::Keypoints keypoints;
    keypoints.num_keypoints = static_cast<uint32_t>(keys.size());
    keypoints.cols = 4;
    for (size_t k = 0; k < keys.size(); ++k) {
      keypoints.data.insert(keypoints.data.end(),
                            {keys.xy[2 * k], keys.xy[2 * k + 1], keys.scale[k], keys.orientation[k]});
    }
    CPFLOC_RETURN_IF_ERROR(database->WriteKeypoints(id, keypoints));
    colmap::Descriptors descriptors;
    descriptors.num_descriptors = static_cast<uint32_t>(keys.size());
    descriptors.data = keys.descriptors;
    CPFLOC_RETURN_IF_ERROR(database->WriteDescriptors(id, descriptors));
  }
  CPFLOC_RETURN_IF_ERROR(database->CommitTransaction());
  return report;
}

}  // namespace cpfloc::importers
