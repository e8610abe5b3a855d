#include "synth/scene_generator.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <limits>
#include <mutex>
#include <thread>
#include <utility>

#include "synth/random.h"
#include "synth/trajectory.h"
#include "util/descriptor.h"
#include "util/progress.h"
#include "util/timer.h"

namespace cpfloc::synth {
namespace {

constexpr double kPi = 3.14159265358979323846;
// Stream tags: independent random streams per kind of work.
constexpr uint64_t kTagLayout = 1;
constexpr uint64_t kTagCamera = 2;
constexpr uint64_t kTagPointUnit = 3;
constexpr uint64_t kTagImageSlots = 4;
constexpr uint64_t kTagQuery = 5;
constexpr uint64_t kTagPointShape = 6;
constexpr uint64_t kTagGroupMember = 7;
constexpr uint64_t kTagImageFeatures = 8;
constexpr uint64_t kTagQueryFeatures = 9;
constexpr uint64_t kTagPointColor = 10;
constexpr uint64_t kTagTrack = 11;
constexpr uint64_t kTagTrajectory = 12;

constexpr int kMaxPlacementAttempts = 12;   // new rays when fewer cameras look than wanted
constexpr size_t kMaxObservers = 64;        // candidates kept per point; tracks are drawn from them
constexpr int kMaxFailedPlacements = 400;   // rays in a row that hit nothing observable
constexpr int kMaxQueryPoseAttempts = 10;
// Per-observation descriptor noise scale is log-normal around descriptor_noise with this spread:
// real tracks mix near-identical and quite different views (castle: p10 47, p90 193).
constexpr double kNoiseLogSpread = 0.7;
constexpr double kFacadeRelief = 0.15;      // metres in front of / behind the façade plane
constexpr double kPointGridCell = 10.0;     // metres, spatial index of points for queries

uint32_t ThreadCount(const SynthOptions& options) {
  if (options.num_threads > 0) return options.num_threads;
  return std::max(1u, std::thread::hardware_concurrency());
}

// Calls body(i) for i in [0, n) on `threads` threads; chunks are claimed dynamically, so results
// must depend on i only (each item seeds its own Rng).
template <typename Body>
void ParallelFor(uint64_t n, uint32_t threads, Progress* progress, Body&& body) {
  constexpr uint64_t kChunk = 256;
  std::atomic<uint64_t> next{0};
  auto worker = [&]() {
    for (;;) {
      const uint64_t begin = next.fetch_add(kChunk);
      if (begin >= n) return;
      const uint64_t end = std::min(n, begin + kChunk);
      for (uint64_t i = begin; i < end; ++i) body(i);
      if (progress != nullptr) progress->Advance(end - begin);
    }
  };
  const uint32_t count = static_cast<uint32_t>(std::min<uint64_t>(threads, (n + kChunk - 1) / kChunk));
  std::vector<std::thread> pool;
  for (uint32_t t = 1; t < count; ++t) pool.emplace_back(worker);
  worker();
  for (std::thread& thread : pool) thread.join();
}

struct PointShape {
  double size_m;       // physical extent of the feature's support region
  double orientation;  // radians
};

PointShape PointShapeOf(uint64_t seed, uint64_t point3D_id) {
  Rng rng(StreamSeed(seed, kTagPointShape, point3D_id));
  PointShape shape;
  shape.size_m = std::exp(rng.Uniform(std::log(0.03), std::log(0.4)));
  shape.orientation = rng.Uniform(-kPi, kPi);
  return shape;
}

double ObservationNoiseScale(Rng& rng) {
  return std::exp(kNoiseLogSpread * rng.Normal() - 0.5 * kNoiseLogSpread * kNoiseLogSpread);
}

// x, y, then the affine shape a11 a12 a21 a22 = scale * rotation(orientation), as COLMAP stores it.
void FillKeypointRow(const Eigen::Vector2d& xy, double scale, double orientation, float* row) {
  const double c = std::cos(orientation) * scale;
  const double s = std::sin(orientation) * scale;
  row[0] = static_cast<float>(xy.x());
  row[1] = static_cast<float>(xy.y());
  row[2] = static_cast<float>(c);
  row[3] = static_cast<float>(-s);
  row[4] = static_cast<float>(s);
  row[5] = static_cast<float>(c);
}

// Keypoint scale in pixels of a point of physical size size_m seen at `depth`.
double PixelScale(const SynthCamera& camera, double size_m, double depth) {
  return std::clamp(camera.focal * size_m / std::max(depth, 1e-3), 1.0, 64.0);
}

void RandomOutlierShape(Rng& rng, double* scale, double* orientation) {
  *scale = std::exp(rng.Uniform(0.0, std::log(40.0)));
  *orientation = rng.Uniform(-kPi, kPi);
}

// Descriptor of a keypoint in no track: a real descriptor of another scene when the scene has an
// outlier source; else a fresh generated vector, or, with real descriptors, the RootSIFT of the
// sum of two real SIFT histograms (a patch holding two structures), so that it resembles real
// features without duplicating any point's prototype.
void OutlierDescriptor(const SyntheticScene& scene, uint64_t seed, Rng& rng, uint8_t* out) {
  if (scene.outlier_descriptor_source != nullptr) {
    const DescriptorSource& other = *scene.outlier_descriptor_source;
    other.Prototype(rng.UniformIndex(other.num_real_descriptors()), seed, out);  // unchanged
    return;
  }
  const DescriptorSource& source = *scene.descriptor_source;
  if (!source.uses_real_descriptors()) {
    GenerateRootSiftLike(rng, out);
    return;
  }
  uint8_t a[128], b[128];
  source.Prototype(rng.UniformIndex(source.distinct_prototypes()), seed, a);
  source.Prototype(rng.UniformIndex(source.distinct_prototypes()), seed, b);
  float sift[128];
  for (int i = 0; i < 128; ++i) {
    sift[i] = static_cast<float>(static_cast<double>(a[i]) * a[i] + static_cast<double>(b[i]) * b[i]);
  }
  SiftToRootSift(sift, out);
}

Eigen::Vector2d NoisyPixel(const Eigen::Vector2d& exact, double sigma, const SynthCamera& camera,
                           Rng& rng) {
  if (sigma <= 0.0) return exact;
  Eigen::Vector2d noisy(exact.x() + sigma * rng.TruncatedNormal(3.0),
                        exact.y() + sigma * rng.TruncatedNormal(3.0));
  noisy.x() = std::clamp(noisy.x(), 0.0, static_cast<double>(camera.width));
  noisy.y() = std::clamp(noisy.y(), 0.0, static_cast<double>(camera.height));
  return noisy;
}

// Stored as float in the database: keep the model's double the same value.
Eigen::Vector2d AsStoredPixel(const Eigen::Vector2d& xy) {
  return Eigen::Vector2d(static_cast<float>(xy.x()), static_cast<float>(xy.y()));
}

// `view` moved back along its optical axis so that a camera `zoom` times its focal sees at
// `depth` what `view` sees there (the plane at that depth keeps its footprint).
CameraView ZoomedView(const CameraView& view, double zoom, double depth) {
  CameraView zoomed = view;
  const Eigen::Vector3d axis = view.cam_from_world_rotation.row(2).transpose();  // world frame
  zoomed.center = view.center - (zoom - 1.0) * depth * axis;
  zoomed.cam_from_world_translation = -view.cam_from_world_rotation * zoomed.center;
  return zoomed;
}

struct PointSample {
  Eigen::Vector3d xyz = Eigen::Vector3d::Zero();
  Eigen::Vector3d normal = Eigen::Vector3d::Zero();
  uint32_t block = 0;
  bool shortened = false;
  double error_sum = 0.0;
  std::vector<uint32_t> observers;     // every map image observing the point, ascending
  double track_uniform = 0.0;          // fixes the point's quantile of the track length law
  std::vector<uint32_t> images;        // image indices (image_id - 1), ascending
  std::vector<Eigen::Vector2d> pixels;  // noisy observations
  std::vector<uint32_t> slots;         // point2D_idx in each image
};

struct Observer {
  uint32_t image = 0;
  Eigen::Vector2d pixel = Eigen::Vector2d::Zero();
};

class Generator {
 public:
  Generator(const SynthOptions& options, SyntheticScene* scene)
      : options_(options), scene_(*scene), threads_(ThreadCount(options)),
        margin_px_(2.0 + 3.0 * options.keypoint_noise_px) {}

  Status Run();

 private:
  void MakeLayoutAndCameras();
  Status MakePoints();
  bool TryPoint(uint32_t reference, const Eigen::Vector2d& pixel, Rng& rng, PointSample* sample,
                std::vector<Observer>* observers, std::vector<uint32_t>* scratch) const;
  Status PlacePoint(uint64_t index, Rng& rng, int group_member, uint32_t group_reference,
                    const Eigen::Vector2d& group_pixel, PointSample* sample) const;
  uint32_t TrackLength(double uniform, double extra_mean) const;
  Status ChooseTracks();
  void MakeImages();
  void MakeReconstructionPoints();
  void MakePrototypes();
  void MakeQueries();
  void BuildPointGrid();

  const SynthOptions& options_;
  SyntheticScene& scene_;
  uint32_t threads_;
  double margin_px_;
  CityLayout layout_;
  std::vector<CameraView> views_;
  std::unique_ptr<CameraGrid> camera_grid_;
  std::vector<PointSample> samples_;
  uint64_t num_groups_ = 0;
  // Spatial index of points (CSR over 2D cells) for the queries' visibility.
  Eigen::Vector2d point_grid_origin_ = Eigen::Vector2d::Zero();
  int point_grid_x_ = 1, point_grid_y_ = 1;
  std::vector<uint64_t> point_grid_offsets_;
  std::vector<uint32_t> point_grid_points_;
};

void Generator::MakeLayoutAndCameras() {
  Rng layout_rng(StreamSeed(options_.seed, kTagLayout, 0));
  layout_ = CityLayout::Create(options_, layout_rng);
  scene_.blocks = layout_.blocks();
  views_.resize(options_.num_images);
  for (uint32_t i = 0; i < options_.num_images; ++i) {
    Rng rng(StreamSeed(options_.seed, kTagCamera, i));
    views_[i] = layout_.SampleStreetCamera(scene_.camera, rng);
  }
  camera_grid_ = std::make_unique<CameraGrid>(views_, options_.max_view_distance_m);
}

uint32_t Generator::TrackLength(double uniform, double extra_mean) const {
  // 2 + geometric (by inversion): many short tracks and a long tail, as in SfM models.
  if (extra_mean <= 0.0) return 2;
  const double p = 1.0 / (extra_mean + 1.0);
  const double extra = std::floor(std::log1p(-uniform) / std::log1p(-p));
  return static_cast<uint32_t>(std::min<double>(options_.num_images, 2.0 + std::min(extra, 1e6)));
}

bool Generator::TryPoint(uint32_t reference, const Eigen::Vector2d& pixel, Rng& rng,
                         PointSample* sample, std::vector<Observer>* observers,
                         std::vector<uint32_t>* scratch) const {
  const CameraView& view = views_[reference];
  const SynthCamera& camera = scene_.camera;
  const Eigen::Vector3d ray_in_camera((pixel.x() - camera.cx) / camera.focal,
                                      (pixel.y() - camera.cy) / camera.focal, 1.0);
  const Eigen::Vector3d ray =
      (view.cam_from_world_rotation.transpose() * ray_in_camera).normalized();
  SurfaceHit hit;
  if (!layout_.RayCast(view.center, ray, view.nearby_blocks, &hit)) return false;
  sample->normal = hit.normal;
  sample->block = hit.block;
  sample->xyz = hit.point + rng.Uniform(-kFacadeRelief, kFacadeRelief) * hit.normal;
  observers->clear();
  camera_grid_->Candidates(sample->xyz, scratch);
  for (uint32_t c : *scratch) {
    Observer observer;
    if (layout_.Observes(views_[c], camera, sample->xyz, sample->normal, sample->block,
                         margin_px_, &observer.pixel)) {
      observer.image = c;
      observers->push_back(observer);
    }
  }
  return observers->size() >= 2;
}

Status Generator::PlacePoint(uint64_t index, Rng& rng, int group_member, uint32_t group_reference,
                             const Eigen::Vector2d& group_pixel, PointSample* sample) const {
  const SynthCamera& camera = scene_.camera;
  const double track_uniform = rng.Uniform();
  // Aim for the requested law while searching, so long tracks land where many cameras look.
  const uint32_t wanted = TrackLength(track_uniform, options_.mean_track_length - 2.0);
  std::vector<Observer> observers, best_observers;
  std::vector<uint32_t> scratch;
  PointSample candidate;
  int attempts = 0, failures = 0;
  while (attempts < kMaxPlacementAttempts) {
    uint32_t reference;
    Eigen::Vector2d pixel;
    if (group_member >= 0) {
      // Group members sit side by side on one image row of one camera, like windows; later
      // attempts jitter around that spot.
      reference = group_reference;
      pixel = group_pixel;
      if (attempts + failures > 0) {
        pixel += Eigen::Vector2d(rng.Uniform(-40, 40), rng.Uniform(-40, 40));
        pixel = pixel.cwiseMax(Eigen::Vector2d::Constant(margin_px_))
                    .cwiseMin(Eigen::Vector2d(camera.width - margin_px_, camera.height - margin_px_));
      }
      if (failures > 20) {  // the row misses the façade: fall back to any ray of any camera
        reference = static_cast<uint32_t>(rng.UniformIndex(options_.num_images));
        pixel = Eigen::Vector2d(rng.Uniform(margin_px_, camera.width - margin_px_),
                                rng.Uniform(margin_px_, camera.height - margin_px_));
      }
    } else {
      reference = static_cast<uint32_t>(rng.UniformIndex(options_.num_images));
      pixel = Eigen::Vector2d(rng.Uniform(margin_px_, camera.width - margin_px_),
                              rng.Uniform(margin_px_, camera.height - margin_px_));
    }
    if (!TryPoint(reference, pixel, rng, &candidate, &observers, &scratch)) {
      if (++failures > kMaxFailedPlacements) {
        return FailedPreconditionError(
            "synth: point " + std::to_string(index + 1) + ": no ray hit a façade seen by 2 map cameras in " +
            std::to_string(kMaxFailedPlacements) + " tries (SynthOptions.max_view_distance_m = " +
            std::to_string(options_.max_view_distance_m) + " too small for the layout?)");
      }
      continue;
    }
    ++attempts;
    if (observers.size() > best_observers.size()) {
      best_observers.swap(observers);
      *sample = candidate;
    }
    if (best_observers.size() >= wanted) break;
  }
  sample->track_uniform = track_uniform;
  sample->observers.clear();
  for (const Observer& observer : best_observers) sample->observers.push_back(observer.image);
  // Keep a random subset of a crowded spot's observers (memory: 4 bytes each per point).
  std::vector<uint32_t>& kept = sample->observers;
  if (kept.size() > kMaxObservers) {
    for (size_t i = 0; i < kMaxObservers; ++i) std::swap(kept[i], kept[i + rng.UniformIndex(kept.size() - i)]);
    kept.resize(kMaxObservers);
  }
  std::sort(kept.begin(), kept.end());
  return Status::Ok();
}

Status Generator::MakePoints() {
  const uint64_t n = options_.num_points;
  const uint32_t group_size = options_.repeated_group_size;
  num_groups_ = std::min<uint64_t>(
      n / group_size,
      static_cast<uint64_t>(std::llround(n * options_.repeated_structure_fraction / group_size)));
  scene_.num_grouped_points = num_groups_ * group_size;
  const uint64_t num_units = num_groups_ + (n - scene_.num_grouped_points);
  samples_.resize(n);
  std::atomic<bool> failed{false};
  Status first_error;
  std::mutex error_mutex;
  Progress progress("synth: placing points", num_units);
  ParallelFor(num_units, threads_, &progress, [&](uint64_t unit) {
    if (failed.load(std::memory_order_relaxed)) return;
    Rng rng(StreamSeed(options_.seed, kTagPointUnit, unit));
    Status status;
    if (unit < num_groups_ && options_.repeated_layout == RepeatedLayout::kScattered) {
      for (uint32_t k = 0; k < group_size && status.ok(); ++k) {
        const uint64_t index = unit * group_size + k;
        status = PlacePoint(index, rng, -1, 0, Eigen::Vector2d::Zero(), &samples_[index]);
      }
    } else if (unit < num_groups_) {
      const SynthCamera& camera = scene_.camera;
      const uint32_t reference = static_cast<uint32_t>(rng.UniformIndex(options_.num_images));
      const double usable = camera.width - 2 * margin_px_;
      const double spacing = std::min(rng.Uniform(25, 60), usable / group_size);
      const double x0 = margin_px_ + rng.Uniform(0, std::max(0.0, usable - spacing * (group_size - 1)));
      const double y = rng.Uniform(margin_px_, camera.height - margin_px_);
      for (uint32_t k = 0; k < group_size && status.ok(); ++k) {
        const uint64_t index = unit * group_size + k;
        status = PlacePoint(index, rng, static_cast<int>(k), reference,
                            Eigen::Vector2d(x0 + k * spacing, y), &samples_[index]);
      }
    } else {
      const uint64_t index = scene_.num_grouped_points + (unit - num_groups_);
      status = PlacePoint(index, rng, -1, 0, Eigen::Vector2d::Zero(), &samples_[index]);
    }
    if (!status.ok()) {
      std::lock_guard<std::mutex> lock(error_mutex);
      if (!failed.exchange(true)) first_error = status;
    }
  });
  progress.Finish();
  if (failed) return first_error;
  return ChooseTracks();
}

Status Generator::ChooseTracks() {
  // Points where fewer cameras look than the law asks get shorter tracks, which would pull the
  // mean down: find, by bisection, the geometric mean `extra` whose capped lengths
  // min(observers, 2 + G(u; extra)) average exactly mean_track_length (monotone in extra).
  auto capped_mean = [&](double extra) {
    double sum = 0.0;
    for (const PointSample& sample : samples_) {
      sum += std::min<size_t>(sample.observers.size(), TrackLength(sample.track_uniform, extra));
    }
    return sum / samples_.size();
  };
  const double target = options_.mean_track_length;
  double lo = target - 2.0, hi = target - 2.0;
  if (capped_mean(lo) < target) {
    hi = std::max(1.0, lo);
    while (capped_mean(hi) < target && hi < 1e4) hi *= 2.0;
    if (capped_mean(hi) < target) {
      double mean_observers = 0.0;
      for (const PointSample& sample : samples_) mean_observers += sample.observers.size();
      return FailedPreconditionError(
          "synth: SynthOptions.mean_track_length = " + std::to_string(target) +
          " is out of reach: points are observed by " + std::to_string(mean_observers / samples_.size()) +
          " map images on average; raise cameras_per_facade_metre or num_images");
    }
    for (int iteration = 0; iteration < 40; ++iteration) {
      const double mid = 0.5 * (lo + hi);
      (capped_mean(mid) < target ? lo : hi) = mid;
    }
  }
  const double extra = hi;
  const SynthCamera& camera = scene_.camera;
  Progress progress("synth: tracks", samples_.size());
  ParallelFor(samples_.size(), threads_, &progress, [&](uint64_t p) {
    PointSample& sample = samples_[p];
    Rng rng(StreamSeed(options_.seed, kTagTrack, p));
    const uint32_t wanted = TrackLength(sample.track_uniform, extra);
    std::vector<uint32_t>& observers = sample.observers;
    const size_t length = std::min<size_t>(wanted, observers.size());
    sample.shortened = length < wanted;
    // `length` observers at random (partial Fisher-Yates), then in image order.
    for (size_t i = 0; i < length; ++i) {
      std::swap(observers[i], observers[i + rng.UniformIndex(observers.size() - i)]);
    }
    observers.resize(length);
    std::sort(observers.begin(), observers.end());
    sample.images = observers;
    std::vector<uint32_t>().swap(observers);
    sample.pixels.clear();
    sample.error_sum = 0.0;
    for (uint32_t image : sample.images) {
      const CameraView& view = views_[image];
      Eigen::Vector2d exact;
      camera.Project(view.cam_from_world_rotation * sample.xyz + view.cam_from_world_translation, &exact);
      const Eigen::Vector2d noisy =
          AsStoredPixel(NoisyPixel(exact, options_.keypoint_noise_px, camera, rng));
      sample.pixels.push_back(noisy);
      sample.error_sum += (noisy - exact).norm();
    }
    sample.slots.assign(length, 0);
  });
  progress.Finish();
  for (const PointSample& sample : samples_) scene_.num_shortened_tracks += sample.shortened;
  return Status::Ok();
}

void Generator::MakeImages() {
  const uint32_t m = options_.num_images;
  // Observations of each image: (point index, position in its track).
  std::vector<std::vector<std::pair<uint32_t, uint8_t>>> observations(m);
  for (uint32_t p = 0; p < samples_.size(); ++p) {
    for (size_t t = 0; t < samples_[p].images.size(); ++t) {
      observations[samples_[p].images[t]].emplace_back(p, static_cast<uint8_t>(t));
    }
  }
  std::vector<colmap::Image> images(m);
  const double outlier_ratio = options_.outlier_fraction / (1.0 - options_.outlier_fraction);
  Progress progress("synth: map images", m);
  ParallelFor(m, threads_, &progress, [&](uint64_t i) {
    const uint32_t image_id = static_cast<uint32_t>(i + 1);
    Rng rng(StreamSeed(options_.seed, kTagImageSlots, image_id));
    const auto& observed = observations[i];
    const size_t num_outliers = static_cast<size_t>(std::llround(observed.size() * outlier_ratio));
    const size_t total = observed.size() + num_outliers;
    // Tracked and untracked keypoints interleave in a random order, as detections do.
    std::vector<uint32_t> slot(total);
    for (size_t s = 0; s < total; ++s) slot[s] = static_cast<uint32_t>(s);
    for (size_t s = total; s > 1; --s) std::swap(slot[s - 1], slot[rng.UniformIndex(s)]);
    colmap::Image& image = images[i];
    image.image_id = image_id;
    char name[32];
    std::snprintf(name, sizeof(name), "img_%06u.jpg", image_id);
    image.name = name;
    image.camera_id = 1;
    const CameraView& view = views_[i];
    image.cam_from_world_rotation = Eigen::Quaterniond(view.cam_from_world_rotation).normalized();
    image.cam_from_world_translation = view.cam_from_world_translation;
    image.points2D.resize(total);
    for (size_t j = 0; j < observed.size(); ++j) {
      PointSample& sample = samples_[observed[j].first];
      const uint32_t s = slot[j];
      image.points2D[s].xy = sample.pixels[observed[j].second];
      image.points2D[s].point3D_id = observed[j].first + 1;
      sample.slots[observed[j].second] = s;  // each track element belongs to one image only
    }
    const SynthCamera& camera = scene_.camera;
    for (size_t j = observed.size(); j < total; ++j) {
      image.points2D[slot[j]].xy = AsStoredPixel(
          Eigen::Vector2d(rng.Uniform(0.5, camera.width - 0.5), rng.Uniform(0.5, camera.height - 0.5)));
    }
  });
  progress.Finish();
  for (colmap::Image& image : images) {
    const uint32_t id = image.image_id;
    scene_.reconstruction.images.emplace_hint(scene_.reconstruction.images.end(), id, std::move(image));
  }
}

void Generator::MakeReconstructionPoints() {
  auto& points = scene_.reconstruction.points3D;
  for (uint64_t p = 0; p < samples_.size(); ++p) {
    PointSample& sample = samples_[p];
    colmap::Point3D point;
    point.point3D_id = p + 1;
    point.xyz = sample.xyz;
    Rng rng(StreamSeed(options_.seed, kTagPointColor, point.point3D_id));
    const auto& base = scene_.blocks[sample.block].color;
    for (int c = 0; c < 3; ++c) {
      point.rgb[c] = static_cast<uint8_t>(std::clamp(base[c] + 25.0 * rng.Normal(), 0.0, 255.0));
    }
    point.error = sample.images.empty() ? 0.0 : sample.error_sum / sample.images.size();
    point.track.resize(sample.images.size());
    for (size_t t = 0; t < sample.images.size(); ++t) {
      point.track[t].image_id = sample.images[t] + 1;
      point.track[t].point2D_idx = sample.slots[t];
    }
    points.emplace_hint(points.end(), point.point3D_id, std::move(point));
    // Keep only what the queries need.
    std::vector<uint32_t>().swap(sample.images);
    std::vector<Eigen::Vector2d>().swap(sample.pixels);
    std::vector<uint32_t>().swap(sample.slots);
  }
}

void Generator::MakePrototypes() {
  const DescriptorSource& source = *scene_.descriptor_source;
  scene_.prototypes.resize(options_.num_points * 128);
  const uint32_t group_size = options_.repeated_group_size;
  const uint64_t num_units = num_groups_ + (options_.num_points - scene_.num_grouped_points);
  Progress progress("synth: descriptor prototypes", num_units);
  ParallelFor(num_units, threads_, &progress, [&](uint64_t unit) {
    // Units take source prototypes 0, 1, 2, ...: a group's members share one.
    if (unit < num_groups_) {
      uint8_t base[128];
      source.Prototype(unit, options_.seed, base);
      for (uint32_t k = 0; k < group_size; ++k) {
        const uint64_t index = unit * group_size + k;
        Rng rng(StreamSeed(options_.seed, kTagGroupMember, index));
        PerturbDescriptor(base, options_.repeated_prototype_noise, rng,
                          scene_.prototypes.data() + index * 128);
      }
    } else {
      const uint64_t index = scene_.num_grouped_points + (unit - num_groups_);
      source.Prototype(unit, options_.seed, scene_.prototypes.data() + index * 128);
    }
  });
  progress.Finish();
}

void Generator::BuildPointGrid() {
  Eigen::Vector2d lo = Eigen::Vector2d::Constant(1e300), hi = Eigen::Vector2d::Constant(-1e300);
  for (const PointSample& sample : samples_) {
    lo = lo.cwiseMin(sample.xyz.head<2>());
    hi = hi.cwiseMax(sample.xyz.head<2>());
  }
  point_grid_origin_ = lo;
  point_grid_x_ = static_cast<int>((hi.x() - lo.x()) / kPointGridCell) + 1;
  point_grid_y_ = static_cast<int>((hi.y() - lo.y()) / kPointGridCell) + 1;
  const size_t cells = static_cast<size_t>(point_grid_x_) * point_grid_y_;
  auto cell_of = [&](const Eigen::Vector3d& xyz) {
    const int cx = static_cast<int>((xyz.x() - lo.x()) / kPointGridCell);
    const int cy = static_cast<int>((xyz.y() - lo.y()) / kPointGridCell);
    return static_cast<size_t>(cy) * point_grid_x_ + cx;
  };
  point_grid_offsets_.assign(cells + 1, 0);
  for (const PointSample& sample : samples_) ++point_grid_offsets_[cell_of(sample.xyz) + 1];
  for (size_t c = 0; c < cells; ++c) point_grid_offsets_[c + 1] += point_grid_offsets_[c];
  point_grid_points_.resize(samples_.size());
  std::vector<uint64_t> fill(point_grid_offsets_.begin(), point_grid_offsets_.end() - 1);
  for (uint32_t p = 0; p < samples_.size(); ++p) point_grid_points_[fill[cell_of(samples_[p].xyz)]++] = p;
}

void Generator::MakeQueries() {
  const uint32_t num_queries = options_.num_queries;
  scene_.queries.resize(num_queries);
  if (num_queries == 0) return;
  BuildPointGrid();
  const SynthCamera& camera = scene_.camera;
  const uint32_t wanted = static_cast<uint32_t>(
      std::llround(options_.features_per_query * (1.0 - options_.EffectiveQueryOutlierFraction())));
  Progress progress("synth: queries", num_queries);
  ParallelFor(num_queries, threads_, &progress, [&](uint64_t q) {
    Rng rng(StreamSeed(options_.seed, kTagQuery, q));
    CameraView best_view;
    uint32_t best_reference = 0;
    std::vector<std::pair<uint32_t, Eigen::Vector2d>> best_visible, visible;
    const bool trajectory = options_.trajectory != SynthTrajectory::kNone;
    for (int attempt = 0; attempt < (trajectory ? 1 : kMaxQueryPoseAttempts); ++attempt) {
      uint32_t reference = 0;
      CameraView view;
      if (trajectory) {
        // The frame's pose is the path's; its reference is the nearest map camera.
        view = TrajectoryView(layout_, options_, q, Rng(StreamSeed(options_.seed, kTagTrajectory, 0)), rng);
        double nearest = std::numeric_limits<double>::infinity();
        for (uint32_t i = 0; i < views_.size(); ++i) {
          const double d = (views_[i].center - view.center).squaredNorm();
          if (d < nearest) {
            nearest = d;
            reference = i;
          }
        }
      } else {
        reference = static_cast<uint32_t>(rng.UniformIndex(options_.num_images));
        view = layout_.PerturbCamera(views_[reference], rng);
      }
      visible.clear();
      const double reach = layout_.max_view_distance();
      const int x0 = std::max(0, static_cast<int>((view.center.x() - reach - point_grid_origin_.x()) / kPointGridCell));
      const int x1 = std::min(point_grid_x_ - 1, static_cast<int>((view.center.x() + reach - point_grid_origin_.x()) / kPointGridCell));
      const int y0 = std::max(0, static_cast<int>((view.center.y() - reach - point_grid_origin_.y()) / kPointGridCell));
      const int y1 = std::min(point_grid_y_ - 1, static_cast<int>((view.center.y() + reach - point_grid_origin_.y()) / kPointGridCell));
      for (int cy = y0; cy <= y1; ++cy) {
        for (int cx = x0; cx <= x1; ++cx) {
          const size_t cell = static_cast<size_t>(cy) * point_grid_x_ + cx;
          for (uint64_t k = point_grid_offsets_[cell]; k < point_grid_offsets_[cell + 1]; ++k) {
            const uint32_t p = point_grid_points_[k];
            const PointSample& sample = samples_[p];
            Eigen::Vector2d pixel;
            if (layout_.Observes(view, camera, sample.xyz, sample.normal, sample.block, margin_px_, &pixel)) {
              visible.emplace_back(p, pixel);
            }
          }
        }
      }
      if (visible.size() > best_visible.size() || attempt == 0) {
        best_visible.swap(visible);
        best_view = view;
        best_reference = reference;
      }
      if (best_visible.size() >= wanted) break;
    }
    // A longer query focal: the same footprint seen from further back along the optical axis.
    const SynthCamera& query_camera = scene_.query_camera;
    if (query_camera.focal != camera.focal && !best_visible.empty()) {
      best_visible.swap(visible);
      std::vector<double> depths;
      for (const auto& entry : visible) {
        depths.push_back((best_view.cam_from_world_rotation * samples_[entry.first].xyz +
                          best_view.cam_from_world_translation).z());
      }
      std::nth_element(depths.begin(), depths.begin() + depths.size() / 2, depths.end());
      best_view = ZoomedView(best_view, query_camera.focal / camera.focal, depths[depths.size() / 2]);
      best_visible.clear();
      for (const auto& [p, map_pixel] : visible) {
        const Eigen::Vector3d in_camera =
            best_view.cam_from_world_rotation * samples_[p].xyz + best_view.cam_from_world_translation;
        Eigen::Vector2d pixel;
        if (query_camera.Project(in_camera, &pixel) && query_camera.IsInside(pixel, margin_px_)) {
          best_visible.emplace_back(p, pixel);
        }
      }
    }
    // Not every visible point is detected: keep `wanted` of them at random.
    std::sort(best_visible.begin(), best_visible.end(),
              [](const auto& a, const auto& b) { return a.first < b.first; });
    const size_t num_true = std::min<size_t>(wanted, best_visible.size());
    for (size_t i = 0; i < num_true; ++i) {
      std::swap(best_visible[i], best_visible[i + rng.UniformIndex(best_visible.size() - i)]);
    }
    best_visible.resize(num_true);
    const size_t total = std::max<size_t>(options_.features_per_query, num_true);
    std::vector<uint32_t> slot(total);
    for (size_t s = 0; s < total; ++s) slot[s] = static_cast<uint32_t>(s);
    for (size_t s = total; s > 1; --s) std::swap(slot[s - 1], slot[rng.UniformIndex(s)]);

    SyntheticQuery& query = scene_.queries[q];
    query.image_id = options_.num_images + 1 + static_cast<uint32_t>(q);
    char name[32];
    std::snprintf(name, sizeof(name), "query_%05u.jpg", static_cast<uint32_t>(q));
    query.name = name;
    query.cam_from_world_rotation = Eigen::Quaterniond(best_view.cam_from_world_rotation).normalized();
    query.cam_from_world_translation = best_view.cam_from_world_translation;
    query.reference_image_id = best_reference + 1;
    query.keypoints.num_keypoints = static_cast<uint32_t>(total);
    query.keypoints.cols = 6;
    query.keypoints.data.assign(total * 6, 0.0f);
    query.descriptors.num_descriptors = static_cast<uint32_t>(total);
    query.descriptors.data.assign(total * 128, 0);
    Rng features_rng(StreamSeed(options_.seed, kTagQueryFeatures, q));
    for (size_t j = 0; j < num_true; ++j) {
      const uint32_t p = best_visible[j].first;
      const uint64_t point3D_id = p + 1;
      const Eigen::Vector2d noisy =
          NoisyPixel(best_visible[j].second, options_.keypoint_noise_px, query_camera, features_rng);
      const PointShape shape = PointShapeOf(options_.seed, point3D_id);
      const double depth = (best_view.cam_from_world_rotation * samples_[p].xyz +
                            best_view.cam_from_world_translation).z();
      FillKeypointRow(noisy, PixelScale(query_camera, shape.size_m, depth),
                      shape.orientation + 0.05 * features_rng.Normal(),
                      query.keypoints.data.data() + slot[j] * 6);
      PerturbDescriptor(scene_.prototypes.data() + p * 128,
                        options_.descriptor_noise * ObservationNoiseScale(features_rng), features_rng,
                        query.descriptors.data.data() + slot[j] * 128);
      query.true_correspondences.push_back({slot[j], point3D_id});
    }
    for (size_t j = num_true; j < total; ++j) {
      double scale, orientation;
      RandomOutlierShape(features_rng, &scale, &orientation);
      const Eigen::Vector2d xy(features_rng.Uniform(0.5, camera.width - 0.5),
                               features_rng.Uniform(0.5, camera.height - 0.5));
      FillKeypointRow(xy, scale, orientation, query.keypoints.data.data() + slot[j] * 6);
      OutlierDescriptor(scene_, options_.seed, features_rng,
                        query.descriptors.data.data() + slot[j] * 128);
    }
    std::sort(query.true_correspondences.begin(), query.true_correspondences.end(),
              [](const auto& a, const auto& b) { return a.keypoint_idx < b.keypoint_idx; });
  });
  progress.Finish();
}

Status Generator::Run() {
  scene_.options = options_;
  scene_.camera = SynthCamera::FromOptions(options_);
  scene_.query_camera = SynthCamera::QueryFromOptions(options_);
  scene_.reconstruction.cameras[1] = scene_.camera.ToColmap(1);
  if (options_.descriptor_source_db.empty()) {
    scene_.descriptor_source = std::make_shared<DescriptorSource>();
  } else {
    auto source = LoadDescriptorSource(options_.descriptor_source_db, options_.seed);
    if (!source.ok()) {
      return source.status().WithContext("SynthOptions.descriptor_source_db");
    }
    scene_.descriptor_source = std::make_shared<DescriptorSource>(std::move(source).value());
  }
  if (!options_.outlier_descriptor_source_db.empty()) {
    auto source = LoadDescriptorSource(options_.outlier_descriptor_source_db, options_.seed);
    if (!source.ok()) return source.status().WithContext("SynthOptions.outlier_descriptor_source_db");
    scene_.outlier_descriptor_source = std::make_shared<DescriptorSource>(std::move(source).value());
  }
  MakeLayoutAndCameras();
  CPFLOC_RETURN_IF_ERROR(MakePoints());
  MakeImages();
  MakeReconstructionPoints();
  MakePrototypes();
  MakeQueries();
  return Status::Ok();
}

}  // namespace

StatusOr<SyntheticScene> GenerateScene(const SynthOptions& options) {
  CPFLOC_RETURN_IF_ERROR(options.Validate());
  const Timer timer;
  SyntheticScene scene;
  Generator generator(options, &scene);
  CPFLOC_RETURN_IF_ERROR(generator.Run());
  scene.generation_seconds = timer.ElapsedSeconds();
  return scene;
}

StatusOr<ImageFeatures> MapImageFeatures(const SyntheticScene& scene, uint32_t image_id) {
  const auto it = scene.reconstruction.images.find(image_id);
  if (it == scene.reconstruction.images.end()) {
    return NotFoundError("synth: no map image with image_id " + std::to_string(image_id));
  }
  const colmap::Image& image = it->second;
  const SynthOptions& options = scene.options;
  const uint64_t num_points = scene.prototypes.size() / 128;
  const Eigen::Matrix3d rotation = image.cam_from_world_rotation.toRotationMatrix();
  const size_t total = image.points2D.size();
  ImageFeatures features;
  features.keypoints.num_keypoints = static_cast<uint32_t>(total);
  features.keypoints.cols = 6;
  features.keypoints.data.resize(total * 6);
  features.descriptors.num_descriptors = static_cast<uint32_t>(total);
  features.descriptors.data.resize(total * 128);
  Rng rng(StreamSeed(options.seed, kTagImageFeatures, image_id));
  for (size_t j = 0; j < total; ++j) {
    const colmap::Point2D& point2D = image.points2D[j];
    float* row = features.keypoints.data.data() + j * 6;
    uint8_t* descriptor = features.descriptors.data.data() + j * 128;
    if (point2D.point3D_id >= 0) {
      const uint64_t id = static_cast<uint64_t>(point2D.point3D_id);
      const auto point = scene.reconstruction.points3D.find(id);
      if (id == 0 || id > num_points || point == scene.reconstruction.points3D.end()) {
        return DataLossError("synth: image " + std::to_string(image_id) + " keypoint " +
                             std::to_string(j) + " observes point3D_id " + std::to_string(id) +
                             ", which has no point or descriptor prototype (" +
                             std::to_string(num_points) + " prototypes)");
      }
      const PointShape shape = PointShapeOf(options.seed, id);
      const double depth = (rotation * point->second.xyz + image.cam_from_world_translation).z();
      FillKeypointRow(point2D.xy, PixelScale(scene.camera, shape.size_m, depth),
                      shape.orientation + 0.05 * rng.Normal(), row);
      PerturbDescriptor(scene.prototypes.data() + (id - 1) * 128,
                        options.descriptor_noise * ObservationNoiseScale(rng), rng, descriptor);
    } else {
      double scale, orientation;
      RandomOutlierShape(rng, &scale, &orientation);
      FillKeypointRow(point2D.xy, scale, orientation, row);
      OutlierDescriptor(scene, options.seed, rng, descriptor);
    }
  }
  return features;
}

}  // namespace cpfloc::synth
