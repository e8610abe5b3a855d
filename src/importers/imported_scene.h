// What the Bundler and NVM importers read, in one neutral form, and its conversion into a
// COLMAP text model + feature database (the input of `cpfloc build`).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <string>
#include <vector>

#include "colmap/reconstruction.h"
#include "importers/lowe_key_file.h"
#include "util/status.h"

namespace cpfloc::importers {

struct SourceImage {
  std::string name;
  bool registered = false;  // unregistered images are left out
  // COLMAP convention (x_cam = R X + t, camera looking down +z, image y down).
  Eigen::Quaterniond cam_from_world_rotation = Eigen::Quaterniond::Identity();
  Eigen::Vector3d cam_from_world_translation = Eigen::Vector3d::Zero();
  colmap::CameraModelId camera_model = colmap::CameraModelId::kSimpleRadial;
  double focal = 0;
  std::vector<double> distortion;  // the parameters after f, cx, cy (RADIAL: k1 k2)
  LoweKeypoints keys;
};

struct SourceObservation {
  uint32_t image = 0;  // index into the images
  uint32_t key = 0;    // keypoint index in that image's key file
  // Pixels relative to the principal point, x right, y down.
  Eigen::Vector2d centred = Eigen::Vector2d::Zero();
};

struct SourcePoint {
  Eigen::Vector3d xyz = Eigen::Vector3d::Zero();
  std::array<uint8_t, 3> rgb{0, 0, 0};
  std::vector<SourceObservation> track;
};

struct ImportReport {
  size_t num_images = 0;       // in the source
  size_t num_registered = 0;   // written
  size_t num_points = 0;       // written (points left with an empty track are dropped)
  size_t num_observations = 0;
  size_t num_dropped_observations = 0;  // on unregistered images, or a keypoint used twice
};

// The principal point of each registered image is where its observations put it
// (key position - centred measurement, averaged: the formats give measurements relative to it
// but not the image size); the image size is twice the principal point. Writes
// OUT/cameras.txt, images.txt, points3D.txt and OUT/database.db (which must not exist).
// Errors name the source, the point and the keypoint index for an observation beyond its key
// file, and a registered image without keypoints.
StatusOr<ImportReport> WriteImportedScene(const std::vector<SourceImage>& images,
                                          const std::vector<SourcePoint>& points,
                                          const std::string& source, const std::string& out_dir);

// "images/0001.jpg" -> "images/0001.key".
std::string KeyFileFor(const std::string& image_path);

}  // namespace cpfloc::importers
