// A synthetic scene in memory: the COLMAP reconstruction of the map, the descriptor prototypes of
// its points, and the queries with exact poses and features. The map images' keypoints and
// descriptors are not stored (about 150 bytes per keypoint would be 2-3 GB at Dubrovnik-like
// scale); MapImageFeatures() regenerates them, deterministically, one image at a time.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "colmap/database.h"
#include "colmap/reconstruction.h"
#include "synth/city_layout.h"
#include "synth/descriptor_source.h"
#include "synth/synth_camera.h"
#include "synth/synth_options.h"

namespace cpfloc::synth {

struct TrueCorrespondence {
  uint32_t keypoint_idx = 0;  // row of the query's keypoints / descriptors
  uint64_t point3D_id = 0;
};

struct SyntheticQuery {
  uint32_t image_id = 0;  // in query_features.db; above every map image id
  std::string name;
  Eigen::Quaterniond cam_from_world_rotation = Eigen::Quaterniond::Identity();
  Eigen::Vector3d cam_from_world_translation = Eigen::Vector3d::Zero();
  uint32_t reference_image_id = 0;  // the map image this pose was perturbed from
  colmap::Keypoints keypoints;      // 6 columns
  colmap::Descriptors descriptors;  // RootSIFT
  std::vector<TrueCorrespondence> true_correspondences;  // by keypoint_idx
};

struct SyntheticScene {
  SynthOptions options;
  SynthCamera camera;                 // camera_id 1 of the map (and of the queries by default)
  SynthCamera query_camera;           // the queries' camera (options.query_focal_length_px)
  colmap::Reconstruction reconstruction;  // point ids 1..N, image ids 1..M
  // Per point: 128 uint8 RootSIFT prototype, row point3D_id - 1.
  std::vector<uint8_t> prototypes;
  std::shared_ptr<const DescriptorSource> descriptor_source;
  // Real descriptors of the keypoints in no track (SynthOptions::outlier_descriptor_source_db);
  // null: outliers are derived from descriptor_source.
  std::shared_ptr<const DescriptorSource> outlier_descriptor_source;
  std::vector<Block> blocks;
  std::vector<SyntheticQuery> queries;
  // Points whose prototype belongs to a repeated-structure group: [0, num_grouped_points).
  uint64_t num_grouped_points = 0;
  // Points whose wanted track length exceeded the cameras observing them (track shortened).
  uint64_t num_shortened_tracks = 0;
  double generation_seconds = 0.0;
};

struct ImageFeatures {
  colmap::Keypoints keypoints;      // one row per points2D entry, same order, 6 columns
  colmap::Descriptors descriptors;  // same rows
};

}  // namespace cpfloc::synth
