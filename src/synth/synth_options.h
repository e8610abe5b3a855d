// Options of `cpfloc synth`: the size and the realism knobs of a synthetic COLMAP reconstruction,
// its feature database and its queries with exact poses. Defaults give a small scene (20k
// points, 60 images, 10 queries) that generates in about a second; Dubrovnik-like scale is
// num_points = 1,890,000, num_images = 6,044, mean_track_length = 5, features_per_query = 5,000.
#pragma once

#include <cstdint>
#include <string>

#include "util/status.h"

namespace cpfloc::synth {

enum class SynthCameraModel { kSimpleRadial, kPinhole };

// Where the members of a repeated-structure group stand.
enum class RepeatedLayout {
  kSideBySide,  // in one image row of one camera, on one façade: a row of identical windows
  // Each member anywhere in the city, like singles: the same façade element on different
  // buildings, so that a descriptor's lookalikes are seen by other images than its own point.
  kScattered,
};

// Issue 15: queries as a sequence along a path instead of scattered views.
enum class SynthTrajectory {
  kNone,     // independent queries near random map cameras
  kVehicle,  // a car's side camera driving round a block at trajectory_speed_mps
  kPhone,    // a pedestrian's phone walking round a block, swaying more
};

struct SynthOptions {
  // --- Size ---
  uint64_t num_points = 20000;     // 3D points, each observed by >= 2 map images
  uint32_t num_images = 60;        // map images
  double mean_track_length = 5.0;  // mean observations per point (>= 2; Dubrovnik: about 5)
  uint32_t num_queries = 10;       // query images with exact reference poses

  // --- One shared camera (map and queries) ---
  SynthCameraModel camera_model = SynthCameraModel::kSimpleRadial;
  uint32_t image_width = 1600;
  uint32_t image_height = 1200;
  double focal_length_px = 1400.0;
  double radial_k = -0.01;  // SIMPLE_RADIAL k; must be 0 with PINHOLE
  // Focal length of the query camera (0: the map camera's). A longer query focal narrows its
  // field of view; the query is then moved back along its optical axis by (f_q / f - 1) times
  // the median depth of the points its map-focal view would see, so that it sees the same
  // footprint (the same points, about as many inliers) at a lower perspective: the telephoto
  // geometry where focal and depth trade off (issue 17). Occlusion is tested from the
  // map-focal view (the footprint), not along the longer lines of sight.
  double query_focal_length_px = 0.0;

  // --- Noise ---
  // Std-dev of the pixel noise added to each projection, per axis, truncated at 3 sigma so that
  // every keypoint lies within 3 * sqrt(2) * sigma of the exact projection.
  double keypoint_noise_px = 0.5;
  // Std-dev of the per-observation descriptor noise in unit-L2 RootSIFT space (each observation
  // draws its own scale around it, log-normally, as real tracks mix easy and hard views). The
  // default gives within-track pairwise L2 distances (uint8 units) like the real castle tracks:
  // synthetic mean 112 / median 100 / p10 52 / p90 186, castle mean 110 / median 97 / p10 47 /
  // p90 193 (random pairs of castle descriptors: mean 425).
  double descriptor_noise = 0.014;

  // --- Ambiguity ---
  // Fraction of points in groups sharing nearly the same descriptor prototype (repetitive
  // façades: a row of identical windows). Members stand as repeated_layout says.
  double repeated_structure_fraction = 0.1;
  uint32_t repeated_group_size = 6;  // points per group (>= 2)
  RepeatedLayout repeated_layout = RepeatedLayout::kSideBySide;
  // Spread of the members' prototypes around the group's one; below descriptor_noise, so a
  // member's observations are about as close to the other members as to their own track.
  double repeated_prototype_noise = 0.006;
  // Fraction of each image's keypoints (map and queries) that are in no track (castle: 0.61).
  double outlier_fraction = 0.5;
  // The queries' own fraction when >= 0 (up to 0.999: a query with 4,000 keypoints and 4 true
  // ones); < 0: outlier_fraction. The map's fraction is bounded (0.95) because every map image
  // would carry f / (1 - f) outliers per observation, which the model never reads.
  double query_outlier_fraction = -1.0;
  uint32_t features_per_query = 4000;  // keypoints per query (true correspondences + outliers)

  // --- Scene layout: a grid of building blocks, cameras in the streets facing the façades ---
  double cameras_per_facade_metre = 1.0;  // map camera density along the façades
  double max_view_distance_m = 60.0;      // a camera observes points up to this distance

  // --- Descriptors ---
  // Optional real COLMAP database (e.g. the castle's map/database.db): its RootSIFT descriptors
  // (and 90-degree rotated / mirrored variants of them) seed the prototypes, so that filtering
  // meets real descriptor statistics. Empty: generate RootSIFT-like vectors.
  std::string descriptor_source_db;
  // Optional real COLMAP database of another scene whose descriptors, unchanged, are the
  // descriptors of the keypoints in no track (queries and map images): clutter that is real but
  // in no map. Empty: each is RootSIFT(a + b) of two source histograms (real source) or a
  // generated vector. Measured on a castle-seeded 100k-point scene: blends add 0.07 step-2
  // matches per outlier keypoint, real descriptors of another scene 0.10-0.13 (south_building,
  // fountain), so blends are the easier clutter (docs/BENCHMARKS.md, hard benchmarks).
  std::string outlier_descriptor_source_db;

  // --- Trajectory (issue 15): the queries are consecutive frames, in name order, of a camera
  // moving round one block (a loop in the street, facing the façades) at trajectory_speed_mps
  // (0: 10 m/s vehicle, 1.4 m/s phone) and trajectory_fps. queries/priors.txt holds GPS-like
  // priors (the true centre plus Gaussian noise of prior_noise_m per horizontal axis, half of it
  // vertically, radius prior_radius_m) and queries/timestamps.txt the frame times.
  SynthTrajectory trajectory = SynthTrajectory::kNone;
  double trajectory_speed_mps = 0.0;
  double trajectory_fps = 10.0;
  double prior_noise_m = 5.0;
  double prior_radius_m = 50.0;

  uint64_t seed = 1;
  bool binary = false;       // write the model as .bin instead of .txt
  // Write only queries/ (and the options): new queries for a map written before with the same
  // options except num_queries, features_per_query and the outlier fractions, which change neither
  // the points nor their descriptor prototypes (so the map's model stays valid for them).
  bool queries_only = false;
  uint32_t num_threads = 0;  // 0: hardware concurrency; the result does not depend on it

  // Names the first bad field, its value and the allowed range.
  Status Validate() const;
  double EffectiveTrajectorySpeed() const {
    if (trajectory_speed_mps > 0) return trajectory_speed_mps;
    return trajectory == SynthTrajectory::kPhone ? 1.4 : 10.0;
  }
  double EffectiveQueryOutlierFraction() const {
    return query_outlier_fraction >= 0.0 ? query_outlier_fraction : outlier_fraction;
  }
};

const char* SynthCameraModelName(SynthCameraModel model);
const char* RepeatedLayoutName(RepeatedLayout layout);  // "side-by-side", "scattered"
const char* SynthTrajectoryName(SynthTrajectory trajectory);  // "none", "vehicle", "phone"

// The options as a JSON object (written to synth_options.json).
std::string SynthOptionsToJson(const SynthOptions& options);

}  // namespace cpfloc::synth
