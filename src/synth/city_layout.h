// The geometry of a synthetic city: a square grid of box-shaped building blocks separated by
// streets, map cameras standing in the streets and facing the façades. Provides what the scene
// generator needs for realistic visibility: ray casting onto façades, occlusion by other blocks
// and a spatial index of the cameras.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "synth/random.h"
#include "synth/synth_camera.h"
#include "synth/synth_options.h"

namespace cpfloc::synth {

struct Block {
  Eigen::Vector2d min = Eigen::Vector2d::Zero();  // footprint corners (x, y), metres
  Eigen::Vector2d max = Eigen::Vector2d::Zero();
  double height = 0.0;
  std::array<uint8_t, 3> color{0, 0, 0};
};

// A posed camera with what the visibility tests need precomputed.
struct CameraView {
  Eigen::Matrix3d cam_from_world_rotation = Eigen::Matrix3d::Identity();
  Eigen::Vector3d cam_from_world_translation = Eigen::Vector3d::Zero();
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  std::vector<uint32_t> nearby_blocks;  // blocks within max_view_distance of the centre
};

struct SurfaceHit {
  Eigen::Vector3d point = Eigen::Vector3d::Zero();
  Eigen::Vector3d normal = Eigen::Vector3d::Zero();  // outward unit normal of the hit face
  uint32_t block = 0;
};

class CityLayout {
 public:
  // Sizes the grid so that the façades offer about num_images / cameras_per_facade_metre metres.
  static CityLayout Create(const SynthOptions& options, Rng& rng);

  const std::vector<Block>& blocks() const { return blocks_; }
  double max_view_distance() const { return max_view_distance_; }

  // A street-level map camera facing a random façade (centre 3-15 m in front of it, 1.4-2 m
  // high, yaw within 35 degrees of the façade normal, looking slightly up), redrawn until at
  // least half of its view shows façades.
  CameraView SampleStreetCamera(const SynthCamera& camera, Rng& rng) const;
  // Fraction of a grid of rays through the image that hit a façade not too obliquely.
  double FacadeCoverage(const CameraView& view, const SynthCamera& camera) const;
  // A camera near `reference` (centre moved 1-3 m within the street, yaw / pitch changed by a few
  // degrees), as a query taken by someone else at the same spot.
  CameraView PerturbCamera(const CameraView& reference, Rng& rng) const;
  CameraView MakeView(const Eigen::Vector3d& center, double yaw, double pitch, double roll) const;

  // First façade or roof hit by the ray within max_distance; false for sky, ground or nothing.
  bool RayCast(const Eigen::Vector3d& origin, const Eigen::Vector3d& direction,
               const std::vector<uint32_t>& candidate_blocks, SurfaceHit* hit) const;
  // True if a block other than `skip_block` cuts the open segment from -> to.
  bool SegmentBlocked(const Eigen::Vector3d& from, const Eigen::Vector3d& to,
                      const std::vector<uint32_t>& candidate_blocks, uint32_t skip_block) const;
  // True if (x, y) is at least `clearance` metres outside every block.
  bool IsInStreet(const Eigen::Vector2d& xy, double clearance) const;

  // Whether `view` observes the surface point (in front, inside the image by `margin_px`, façade
  // facing it within 75 degrees, within max_view_distance, not occluded); fills the exact pixel.
  bool Observes(const CameraView& view, const SynthCamera& camera, const Eigen::Vector3d& point,
                const Eigen::Vector3d& normal, uint32_t block, double margin_px,
                Eigen::Vector2d* pixel) const;

 private:
  CameraView SampleStreetCameraOnce(Rng& rng) const;
  std::vector<uint32_t> BlocksNear(const Eigen::Vector2d& xy, double radius) const;

  std::vector<Block> blocks_;
  double max_view_distance_ = 0.0;
};

// Uniform 2D grid over camera centres (cell = max view distance) to find the cameras that may
// observe a point without testing all of them.
class CameraGrid {
 public:
  CameraGrid(const std::vector<CameraView>& views, double cell_size);
  // Indices of cameras whose centre is within cell_size of `point` (and some a little farther).
  void Candidates(const Eigen::Vector3d& point, std::vector<uint32_t>* out) const;

 private:
  double cell_size_;
  Eigen::Vector2d origin_;
  int cells_x_ = 1;
  int cells_y_ = 1;
  std::vector<std::vector<uint32_t>> cells_;
};

}  // namespace cpfloc::synth
