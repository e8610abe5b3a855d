#include "synth/city_layout.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace cpfloc::synth {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDegree = kPi / 180.0;
constexpr double kBlockPitch = 56.0;     // block + street, metres
constexpr double kNominalBlock = 40.0;   // block side before random insets
constexpr double kMaxInset = 3.0;        // streets are 16-22 m wide (between 40 m blocks)
constexpr double kMinFacingCosine = 0.2588;  // cos(75 deg): steeper views are not matched
constexpr double kMinDepth = 1.0;

// Slab test of the segment origin + t * direction, t in (t_min, t_max), against a block.
bool IntersectBlock(const Block& block, const Eigen::Vector3d& origin,
                    const Eigen::Vector3d& direction, double t_min, double t_max,
                    double* t_enter_out, int* enter_axis_out) {
  const double lo[3] = {block.min.x(), block.min.y(), 0.0};
  const double hi[3] = {block.max.x(), block.max.y(), block.height};
  double t_enter = t_min;
  double t_exit = t_max;
  int enter_axis = -1;
  for (int axis = 0; axis < 3; ++axis) {
    const double o = origin[axis];
    const double d = direction[axis];
    if (std::abs(d) < 1e-12) {
      if (o < lo[axis] || o > hi[axis]) return false;
      continue;
    }
    double t0 = (lo[axis] - o) / d;
    double t1 = (hi[axis] - o) / d;
    if (t0 > t1) std::swap(t0, t1);
    if (t0 > t_enter) {
      t_enter = t0;
      enter_axis = axis;
    }
    t_exit = std::min(t_exit, t1);
    if (t_enter >= t_exit) return false;
  }
  if (t_enter_out != nullptr) *t_enter_out = t_enter;
  if (enter_axis_out != nullptr) *enter_axis_out = enter_axis;
  return true;
}

}  // namespace

CityLayout CityLayout::Create(const SynthOptions& options, Rng& rng) {
  CityLayout layout;
  layout.max_view_distance_ = options.max_view_distance_m;
  const double facade_metres = options.num_images / options.cameras_per_facade_metre;
  const int blocks_per_side = std::max(
      1, static_cast<int>(std::lround(std::sqrt(facade_metres / (4.0 * kNominalBlock)))));
  // A small scene is one building, sized so that the cameras keep the requested density.
  const double block_side =
      blocks_per_side > 1 ? kNominalBlock : std::clamp(facade_metres / 4.0, 6.0, kNominalBlock);
  const double max_inset = kMaxInset * block_side / kNominalBlock;
  for (int by = 0; by < blocks_per_side; ++by) {
    for (int bx = 0; bx < blocks_per_side; ++bx) {
      Block block;
      block.min = Eigen::Vector2d(bx * kBlockPitch + rng.Uniform(0, max_inset),
                                  by * kBlockPitch + rng.Uniform(0, max_inset));
      block.max = Eigen::Vector2d(bx * kBlockPitch + block_side - rng.Uniform(0, max_inset),
                                  by * kBlockPitch + block_side - rng.Uniform(0, max_inset));
      block.height = rng.Uniform(8.0, 25.0);
      // Stone and plaster colours.
      const double shade = rng.Uniform(120, 220);
      block.color = {static_cast<uint8_t>(shade), static_cast<uint8_t>(shade * rng.Uniform(0.8, 0.95)),
                     static_cast<uint8_t>(shade * rng.Uniform(0.6, 0.85))};
      layout.blocks_.push_back(block);
    }
  }
  return layout;
}

std::vector<uint32_t> CityLayout::BlocksNear(const Eigen::Vector2d& xy, double radius) const {
  std::vector<uint32_t> near;
  for (uint32_t b = 0; b < blocks_.size(); ++b) {
    const Eigen::Vector2d closest = xy.cwiseMax(blocks_[b].min).cwiseMin(blocks_[b].max);
    if ((closest - xy).squaredNorm() <= radius * radius) near.push_back(b);
  }
  return near;
}

CameraView CityLayout::MakeView(const Eigen::Vector3d& center, double yaw, double pitch,
                                double roll) const {
  const Eigen::Vector3d up(0, 0, 1);
  const Eigen::Vector3d forward(std::cos(pitch) * std::cos(yaw), std::cos(pitch) * std::sin(yaw),
                                std::sin(pitch));
  const Eigen::Vector3d level_right = forward.cross(up).normalized();
  const Eigen::Vector3d level_down = forward.cross(level_right);
  // Roll turns the image axes about the optical axis.
  const Eigen::Vector3d right = std::cos(roll) * level_right + std::sin(roll) * level_down;
  const Eigen::Vector3d down = forward.cross(right);
  Eigen::Matrix3d world_from_cam;
  world_from_cam.col(0) = right;
  world_from_cam.col(1) = down;
  world_from_cam.col(2) = forward;
  CameraView view;
  view.cam_from_world_rotation = world_from_cam.transpose();
  view.cam_from_world_translation = -view.cam_from_world_rotation * center;
  view.center = center;
  view.nearby_blocks = BlocksNear(center.head<2>(), max_view_distance_);
  return view;
}

CameraView CityLayout::SampleStreetCamera(const SynthCamera& camera, Rng& rng) const {
  // A photographer frames buildings: redraw views that show mostly sky, ground or grazing walls.
  constexpr int kMaxDraws = 30;
  constexpr double kMinFacadeCoverage = 0.5;
  CameraView best;
  double best_coverage = -1.0;
  for (int draw = 0; draw < kMaxDraws && best_coverage < kMinFacadeCoverage; ++draw) {
    CameraView view = SampleStreetCameraOnce(rng);
    const double coverage = FacadeCoverage(view, camera);
    if (coverage > best_coverage) {
      best_coverage = coverage;
      best = std::move(view);
    }
  }
  return best;
}

double CityLayout::FacadeCoverage(const CameraView& view, const SynthCamera& camera) const {
  constexpr int kCols = 8, kRows = 6;
  int hits = 0;
  for (int r = 0; r < kRows; ++r) {
    for (int c = 0; c < kCols; ++c) {
      const Eigen::Vector3d ray_in_camera(((c + 0.5) * camera.width / kCols - camera.cx) / camera.focal,
                                          ((r + 0.5) * camera.height / kRows - camera.cy) / camera.focal,
                                          1.0);
      const Eigen::Vector3d ray = (view.cam_from_world_rotation.transpose() * ray_in_camera).normalized();
      SurfaceHit hit;
      if (RayCast(view.center, ray, view.nearby_blocks, &hit) &&
          -ray.dot(hit.normal) >= kMinFacingCosine) {
        ++hits;
      }
    }
  }
  return static_cast<double>(hits) / (kCols * kRows);
}

CameraView CityLayout::SampleStreetCameraOnce(Rng& rng) const {
  const Block& block = blocks_[rng.UniformIndex(blocks_.size())];
  const int side = static_cast<int>(rng.UniformIndex(4));  // -x, +x, -y, +y
  const double along = rng.Uniform();
  const double distance = rng.Uniform(3.0, 15.0);  // streets are at least 16 m wide
  Eigen::Vector2d on_facade;
  Eigen::Vector2d outward;
  switch (side) {
    case 0:
      on_facade = {block.min.x(), block.min.y() + along * (block.max.y() - block.min.y())};
      outward = {-1, 0};
      break;
    case 1:
      on_facade = {block.max.x(), block.min.y() + along * (block.max.y() - block.min.y())};
      outward = {1, 0};
      break;
    case 2:
      on_facade = {block.min.x() + along * (block.max.x() - block.min.x()), block.min.y()};
      outward = {0, -1};
      break;
    default:
      on_facade = {block.min.x() + along * (block.max.x() - block.min.x()), block.max.y()};
      outward = {0, 1};
      break;
  }
  const Eigen::Vector2d xy = on_facade + distance * outward;
  const Eigen::Vector3d center(xy.x(), xy.y(), rng.Uniform(1.4, 2.0));
  const double yaw = std::atan2(-outward.y(), -outward.x()) + rng.Uniform(-35, 35) * kDegree;
  const double pitch = rng.Uniform(-3, 15) * kDegree;
  const double roll = rng.TruncatedNormal(3.0) * kDegree;
  return MakeView(center, yaw, pitch, roll);
}

CameraView CityLayout::PerturbCamera(const CameraView& reference, Rng& rng) const {
  const Eigen::Matrix3d world_from_cam = reference.cam_from_world_rotation.transpose();
  const Eigen::Vector3d forward = world_from_cam.col(2);
  const double yaw = std::atan2(forward.y(), forward.x());
  const double pitch = std::asin(std::clamp(forward.z(), -1.0, 1.0));
  Eigen::Vector3d center = reference.center;
  for (int attempt = 0; attempt < 50; ++attempt) {
    const double angle = rng.Uniform(0, 2 * kPi);
    const double step = rng.Uniform(1.0, 3.0);
    const Eigen::Vector2d xy =
        reference.center.head<2>() + step * Eigen::Vector2d(std::cos(angle), std::sin(angle));
    if (IsInStreet(xy, 1.0)) {
      center = Eigen::Vector3d(xy.x(), xy.y(), rng.Uniform(1.4, 2.0));
      break;
    }
  }
  return MakeView(center, yaw + rng.Uniform(-12, 12) * kDegree,
                  pitch + rng.Uniform(-4, 4) * kDegree, rng.TruncatedNormal(3.0) * kDegree);
}

bool CityLayout::RayCast(const Eigen::Vector3d& origin, const Eigen::Vector3d& direction,
                         const std::vector<uint32_t>& candidate_blocks, SurfaceHit* hit) const {
  double best_t = max_view_distance_;
  // The ground ends the ray: ground texture is not modelled.
  if (direction.z() < 0.0) best_t = std::min(best_t, -origin.z() / direction.z());
  bool found = false;
  for (uint32_t b : candidate_blocks) {
    double t = 0.0;
    int axis = -1;
    if (IntersectBlock(blocks_[b], origin, direction, 1e-9, best_t, &t, &axis) && axis >= 0) {
      best_t = t;
      found = true;
      hit->block = b;
      hit->normal = Eigen::Vector3d::Zero();
      hit->normal[axis] = direction[axis] > 0 ? -1.0 : 1.0;
    }
  }
  if (!found) return false;
  hit->point = origin + best_t * direction;
  return true;
}

bool CityLayout::SegmentBlocked(const Eigen::Vector3d& from, const Eigen::Vector3d& to,
                                const std::vector<uint32_t>& candidate_blocks,
                                uint32_t skip_block) const {
  const Eigen::Vector3d direction = to - from;
  for (uint32_t b : candidate_blocks) {
    if (b == skip_block) continue;
    if (IntersectBlock(blocks_[b], from, direction, 1e-9, 1.0 - 1e-9, nullptr, nullptr)) {
      return true;
    }
  }
  return false;
}

bool CityLayout::IsInStreet(const Eigen::Vector2d& xy, double clearance) const {
  for (const Block& block : blocks_) {
    if (xy.x() > block.min.x() - clearance && xy.x() < block.max.x() + clearance &&
        xy.y() > block.min.y() - clearance && xy.y() < block.max.y() + clearance) {
      return false;
    }
  }
  return true;
}

bool CityLayout::Observes(const CameraView& view, const SynthCamera& camera,
                          const Eigen::Vector3d& point, const Eigen::Vector3d& normal,
                          uint32_t block, double margin_px, Eigen::Vector2d* pixel) const {
  const Eigen::Vector3d to_camera = view.center - point;
  const double distance2 = to_camera.squaredNorm();
  if (distance2 > max_view_distance_ * max_view_distance_) return false;
  if (to_camera.dot(normal) < kMinFacingCosine * std::sqrt(distance2)) return false;
  const Eigen::Vector3d in_camera =
      view.cam_from_world_rotation * point + view.cam_from_world_translation;
  if (in_camera.z() < kMinDepth) return false;
  if (!camera.Project(in_camera, pixel) || !camera.IsInside(*pixel, margin_px)) return false;
  return !SegmentBlocked(point, view.center, view.nearby_blocks, block);
}

CameraGrid::CameraGrid(const std::vector<CameraView>& views, double cell_size)
    : cell_size_(cell_size) {
  Eigen::Vector2d lo = Eigen::Vector2d::Constant(std::numeric_limits<double>::max());
  Eigen::Vector2d hi = Eigen::Vector2d::Constant(std::numeric_limits<double>::lowest());
  for (const CameraView& view : views) {
    lo = lo.cwiseMin(view.center.head<2>());
    hi = hi.cwiseMax(view.center.head<2>());
  }
  if (views.empty()) lo = hi = Eigen::Vector2d::Zero();
  origin_ = lo;
  cells_x_ = static_cast<int>((hi.x() - lo.x()) / cell_size_) + 1;
  cells_y_ = static_cast<int>((hi.y() - lo.y()) / cell_size_) + 1;
  cells_.resize(static_cast<size_t>(cells_x_) * cells_y_);
  for (uint32_t i = 0; i < views.size(); ++i) {
    const int cx = static_cast<int>((views[i].center.x() - origin_.x()) / cell_size_);
    const int cy = static_cast<int>((views[i].center.y() - origin_.y()) / cell_size_);
    cells_[static_cast<size_t>(cy) * cells_x_ + cx].push_back(i);
  }
}

void CameraGrid::Candidates(const Eigen::Vector3d& point, std::vector<uint32_t>* out) const {
  out->clear();
  const int px = static_cast<int>(std::floor((point.x() - origin_.x()) / cell_size_));
  const int py = static_cast<int>(std::floor((point.y() - origin_.y()) / cell_size_));
  for (int cy = std::max(0, py - 1); cy <= std::min(cells_y_ - 1, py + 1); ++cy) {
    for (int cx = std::max(0, px - 1); cx <= std::min(cells_x_ - 1, px + 1); ++cx) {
      const auto& cell = cells_[static_cast<size_t>(cy) * cells_x_ + cx];
      out->insert(out->end(), cell.begin(), cell.end());
    }
  }
}

}  // namespace cpfloc::synth
