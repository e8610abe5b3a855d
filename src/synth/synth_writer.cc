#include "synth/synth_writer.h"

#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <sstream>
#include <thread>

#include <spdlog/spdlog.h>

#include "colmap/database.h"
#include "colmap/pose_file.h"
#include "colmap/query_list.h"
#include "colmap/reconstruction_io.h"
#include "synth/random.h"
#include "synth/scene_generator.h"
#include "util/progress.h"
#include "util/timer.h"

namespace cpfloc::synth {
namespace {

namespace fs = std::filesystem;

constexpr uint32_t kImagesPerTransaction = 32;

Status WriteTextFile(const fs::path& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary);
  out << text;
  out.close();
  if (!out) return InternalError("synth: cannot write " + path.string());
  return Status::Ok();
}

struct DatasetCounts {
  uint64_t observations = 0;
  uint64_t map_keypoints = 0;
  uint64_t query_keypoints = 0;
  uint64_t true_correspondences = 0;
  size_t min_true_correspondences = 0;
  uint64_t database_bytes = 0;
};

// Map images' features, generated in parallel batches and written one transaction per batch, so
// that only a batch of descriptors is in memory at a time.
Status WriteMapDatabase(const SyntheticScene& scene, const SynthOptions& options,
                        const fs::path& path, DatasetCounts* counts) {
  CPFLOC_ASSIGN_OR_RETURN(std::unique_ptr<colmap::FeatureDatabase> database,
                          colmap::FeatureDatabase::Create(path.string()));
  CPFLOC_RETURN_IF_ERROR(database->WriteCamera(scene.camera.ToColmap(1)));
  std::vector<uint32_t> image_ids;
  for (const auto& [id, image] : scene.reconstruction.images) image_ids.push_back(id);
  const uint32_t threads =
      options.num_threads > 0 ? options.num_threads : std::max(1u, std::thread::hardware_concurrency());
  Progress progress("synth: map database", image_ids.size());
  for (size_t begin = 0; begin < image_ids.size(); begin += kImagesPerTransaction) {
    const size_t end = std::min(image_ids.size(), begin + kImagesPerTransaction);
    std::vector<StatusOr<ImageFeatures>> batch(end - begin, InternalError("not generated"));
    std::vector<std::thread> pool;
    for (uint32_t t = 0; t < threads; ++t) {
      pool.emplace_back([&, t]() {
        for (size_t i = begin + t; i < end; i += threads) {
          batch[i - begin] = MapImageFeatures(scene, image_ids[i]);
        }
      });
    }
    for (std::thread& thread : pool) thread.join();
    CPFLOC_RETURN_IF_ERROR(database->BeginTransaction());
    for (size_t i = begin; i < end; ++i) {
      if (!batch[i - begin].ok()) return batch[i - begin].status();
      const colmap::Image& image = scene.reconstruction.images.at(image_ids[i]);
      const ImageFeatures& features = *batch[i - begin];
      CPFLOC_RETURN_IF_ERROR(database->WriteImage({image.image_id, image.name, image.camera_id}));
      CPFLOC_RETURN_IF_ERROR(database->WriteKeypoints(image.image_id, features.keypoints));
      CPFLOC_RETURN_IF_ERROR(database->WriteDescriptors(image.image_id, features.descriptors));
      counts->map_keypoints += features.keypoints.num_keypoints;
    }
    CPFLOC_RETURN_IF_ERROR(database->CommitTransaction());
    progress.Advance(end - begin);
  }
  progress.Finish();
  return Status::Ok();
}

// A trajectory's GPS-like priors (the true centre plus Gaussian noise: prior_noise_m per
// horizontal axis, half of it vertically) and its frame times (frame / fps).
Status WriteTrajectoryFiles(const SyntheticScene& scene, const fs::path& dir) {
  const SynthOptions& o = scene.options;
  std::string priors =
      "# GPS-like priors of the trajectory's frames: name x y z radius_m (world frame). Noise " +
      std::to_string(o.prior_noise_m) + " m per horizontal axis, half vertically.\n";
  std::string times = "# Capture time of each frame: name seconds (frame / " +
                      std::to_string(o.trajectory_fps) + " fps)\n";
  char line[256];
  for (size_t q = 0; q < scene.queries.size(); ++q) {
    const SyntheticQuery& query = scene.queries[q];
    const Eigen::Vector3d centre = -(query.cam_from_world_rotation.toRotationMatrix().transpose() *
                                     query.cam_from_world_translation);
    Rng rng(StreamSeed(o.seed, /*tag=*/13, q));
    const Eigen::Vector3d noisy = centre + Eigen::Vector3d(o.prior_noise_m * rng.Normal(),
                                                           o.prior_noise_m * rng.Normal(),
                                                           0.5 * o.prior_noise_m * rng.Normal());
    std::snprintf(line, sizeof(line), "%s %.6f %.6f %.6f %.3f\n", query.name.c_str(), noisy.x(),
                  noisy.y(), noisy.z(), o.prior_radius_m);
    priors += line;
    std::snprintf(line, sizeof(line), "%s %.6f\n", query.name.c_str(),
                  static_cast<double>(q) / o.trajectory_fps);
    times += line;
  }
  CPFLOC_RETURN_IF_ERROR(WriteTextFile(dir / "priors.txt", priors));
  return WriteTextFile(dir / "timestamps.txt", times);
}

Status WriteQueries(const SyntheticScene& scene, const fs::path& dir, DatasetCounts* counts) {
  std::vector<colmap::QueryEntry> names, with_intrinsics;
  std::vector<colmap::NamedPose> poses;
  colmap::Camera query_camera = scene.query_camera.ToColmap(0);
  std::string correspondences =
      "# Exact correspondences of each query: name keypoint_idx point3D_id (keypoint_idx = row in\n"
      "# query_features.db, point3D_id as in map/points3D). Every other keypoint is an outlier.\n";
  counts->min_true_correspondences = scene.queries.empty() ? 0 : SIZE_MAX;
  for (const SyntheticQuery& query : scene.queries) {
    names.push_back({query.name, std::nullopt});
    with_intrinsics.push_back({query.name, query_camera});
    poses.push_back({query.name, query.cam_from_world_rotation, query.cam_from_world_translation});
    for (const TrueCorrespondence& c : query.true_correspondences) {
      correspondences += query.name + " " + std::to_string(c.keypoint_idx) + " " +
                         std::to_string(c.point3D_id) + "\n";
    }
    counts->query_keypoints += query.keypoints.num_keypoints;
    counts->true_correspondences += query.true_correspondences.size();
    counts->min_true_correspondences =
        std::min(counts->min_true_correspondences, query.true_correspondences.size());
  }
  CPFLOC_RETURN_IF_ERROR(colmap::WriteQueryList(names, (dir / "query_list.txt").string()));
  CPFLOC_RETURN_IF_ERROR(
      colmap::WriteQueryList(with_intrinsics, (dir / "queries_with_intrinsics.txt").string()));
  CPFLOC_RETURN_IF_ERROR(colmap::WritePoseFile(poses, (dir / "reference_poses.txt").string()));
  CPFLOC_RETURN_IF_ERROR(WriteTextFile(dir / "true_correspondences.txt", correspondences));
  if (scene.options.trajectory != SynthTrajectory::kNone) {
    CPFLOC_RETURN_IF_ERROR(WriteTrajectoryFiles(scene, dir));
  }

  CPFLOC_ASSIGN_OR_RETURN(std::unique_ptr<colmap::FeatureDatabase> database,
                          colmap::FeatureDatabase::Create((dir / "query_features.db").string()));
  CPFLOC_RETURN_IF_ERROR(database->WriteCamera(scene.query_camera.ToColmap(1)));
  CPFLOC_RETURN_IF_ERROR(database->BeginTransaction());
  for (const SyntheticQuery& query : scene.queries) {
    CPFLOC_RETURN_IF_ERROR(database->WriteImage({query.image_id, query.name, 1}));
    CPFLOC_RETURN_IF_ERROR(database->WriteKeypoints(query.image_id, query.keypoints));
    CPFLOC_RETURN_IF_ERROR(database->WriteDescriptors(query.image_id, query.descriptors));
  }
  return database->CommitTransaction();
}

std::string SynthReadme(const SyntheticScene& scene, const SynthOptions& options,
                        const DatasetCounts& counts, double write_seconds) {
  const auto& reconstruction = scene.reconstruction;
  std::ostringstream md;
  md << "# Synthetic localization dataset (cpfloc synth)\n\n"
     << "Generated by `cpfloc synth` (cpfloc " << CPFLOC_VERSION_STRING << "), seed " << options.seed
     << ". **Everything here is synthetic**: a city of " << scene.blocks.size()
     << " box-shaped building blocks, map cameras standing in its streets facing the façades, "
        "3D points on the façades, queries near (not at) map cameras. Same options and seed give "
        "the same files. Options: `synth_options.json`.\n\n"
     << "Layout as `strecha_castle_p30`: `map/` holds the COLMAP model ("
     << (options.binary ? "binary" : "text") << "), `map/database.db` (one keypoint row per "
        "points2D entry of each image, same order; 6-column keypoints; RootSIFT descriptors), "
        "`map/map_image_list.txt`; `queries/` holds `query_list.txt`, "
        "`queries_with_intrinsics.txt` (hloc: name MODEL w h params), `reference_poses.txt` "
        "(exact world-to-camera poses, x_cam = R(q) X + t), `query_features.db` (query image ids "
        "above every map id) and `true_correspondences.txt` (query keypoint row -> point3D_id).\n\n"
     << "## Counts\n\n"
     << "| item | value |\n|---|---|\n"
     << "| 3D points | " << reconstruction.points3D.size() << " |\n"
     << "| map images | " << reconstruction.images.size() << " |\n"
     << "| observations | " << counts.observations << " |\n"
     << "| mean track length | "
     << (reconstruction.points3D.empty() ? 0.0
                                         : static_cast<double>(counts.observations) / reconstruction.points3D.size())
     << " (requested " << options.mean_track_length << ") |\n"
     << "| points in repeated-structure groups | " << scene.num_grouped_points << " |\n"
     << "| tracks shorter than drawn (too few cameras look there) | " << scene.num_shortened_tracks << " |\n"
     << "| map keypoints (incl. outliers) | " << counts.map_keypoints << " |\n"
     << "| queries | " << scene.queries.size() << " |\n"
     << "| query keypoints | " << counts.query_keypoints << " |\n"
     << "| true query correspondences (total / min per query) | " << counts.true_correspondences
     << " / " << counts.min_true_correspondences << " |\n"
     << "| map/database.db bytes | " << counts.database_bytes << " |\n"
     << "| generation time (s) | " << scene.generation_seconds << " |\n"
     << "| write time (s) | " << write_seconds << " |\n\n"
     << "Camera: " << SynthCameraModelName(options.camera_model) << " " << options.image_width << "x"
     << options.image_height << ", f = " << options.focal_length_px
     << (options.camera_model == SynthCameraModel::kSimpleRadial ? ", k = " + std::to_string(options.radial_k) : "")
     << ", principal point at the image centre (camera_id 1, shared by map and queries"
     << (options.query_focal_length_px > 0.0
             ? "; the queries have f = " + std::to_string(options.query_focal_length_px) +
                   ", moved back along their optical axis to see the same footprint"
             : std::string())
     << ").\n"
     << "Keypoint noise: " << options.keypoint_noise_px << " px per axis (Gaussian truncated at 3 sigma). "
     << "Descriptor noise: " << options.descriptor_noise << " (unit-L2 RootSIFT space). Descriptor "
        "prototypes: "
     << (options.descriptor_source_db.empty() ? std::string("generated RootSIFT-like vectors")
                                              : "real descriptors of " + options.descriptor_source_db)
     << ". Keypoints in no track: "
     << (options.outlier_descriptor_source_db.empty()
             ? std::string("descriptors derived from the prototype source")
             : "real descriptors of " + options.outlier_descriptor_source_db)
     << ".\n";
  return md.str();
}

Status WriteAll(const SyntheticScene& scene, const SynthOptions& options, const fs::path& root,
                double* write_seconds) {
  Timer timer;
  std::error_code ec;
  fs::create_directories(root / "map", ec);
  if (!ec) fs::create_directories(root / "queries", ec);
  if (ec) return InternalError("synth: cannot create " + root.string() + ": " + ec.message());

  DatasetCounts counts;
  for (const auto& [id, point] : scene.reconstruction.points3D) counts.observations += point.track.size();
  const std::string map_dir = (root / "map").string();
  if (options.queries_only) {
    fs::remove(root / "map", ec);
  } else {
    {
      Progress progress("synth: map model", 1);
      CPFLOC_RETURN_IF_ERROR(options.binary
                                 ? colmap::WriteReconstructionBinary(scene.reconstruction, map_dir)
                                 : colmap::WriteReconstructionText(scene.reconstruction, map_dir));
      progress.Advance();
    }
    std::string image_list;
    for (const auto& [id, image] : scene.reconstruction.images) image_list += image.name + "\n";
    CPFLOC_RETURN_IF_ERROR(WriteTextFile(root / "map" / "map_image_list.txt", image_list));
    CPFLOC_RETURN_IF_ERROR(WriteMapDatabase(scene, options, root / "map" / "database.db", &counts));
    counts.database_bytes = fs::file_size(root / "map" / "database.db", ec);
  }
  CPFLOC_RETURN_IF_ERROR(WriteQueries(scene, root / "queries", &counts));
  *write_seconds = timer.ElapsedSeconds();
  CPFLOC_RETURN_IF_ERROR(WriteTextFile(root / "synth_options.json", SynthOptionsToJson(options)));
  CPFLOC_RETURN_IF_ERROR(
      WriteTextFile(root / "SYNTH.md", SynthReadme(scene, options, counts, *write_seconds)));
  return Status::Ok();
}


fs::path NormalisedOutput(const std::string& out_dir) {
  fs::path out = fs::path(out_dir).lexically_normal();
  if (!out.has_filename()) out = out.parent_path();  // "dir/" -> "dir"
  return out;
}

// The output must not exist, or be an empty directory.
Status CheckOutputDirectory(const fs::path& out, bool* exists) {
  std::error_code ec;
  *exists = fs::exists(out, ec);
  if (!*exists) return Status::Ok();
  if (!fs::is_directory(out, ec)) {
    return FailedPreconditionError("synth: output " + out.string() + " exists and is not a directory");
  }
  if (!fs::is_empty(out, ec)) {
    return FailedPreconditionError("synth: output directory " + out.string() +
                                   " exists and is not empty; refusing to overwrite it");
  }
  return Status::Ok();
}

}  // namespace

Status WriteSyntheticDataset(const SyntheticScene& scene, const SynthOptions& options,
                             const std::string& out_dir) {
  if (out_dir.empty()) return InvalidArgumentError("synth: the output directory is empty");
  std::error_code ec;
  const fs::path out = NormalisedOutput(out_dir);
  bool exists = false;
  CPFLOC_RETURN_IF_ERROR(CheckOutputDirectory(out, &exists));
  const fs::path temporary = out.string() + ".tmp-" + std::to_string(::getpid());
  fs::remove_all(temporary, ec);  // a leftover of an earlier run of this same pid
  double write_seconds = 0.0;
  Status status = WriteAll(scene, options, temporary, &write_seconds);
  if (status.ok() && exists) {
    fs::remove(out, ec);  // empty, checked above
    if (ec) status = InternalError("synth: cannot replace empty " + out.string() + ": " + ec.message());
  }
  if (status.ok()) {
    fs::rename(temporary, out, ec);
    if (ec) {
      status = InternalError("synth: cannot rename " + temporary.string() + " to " + out.string() +
                             ": " + ec.message());
    }
  }
  if (!status.ok()) {
    fs::remove_all(temporary, ec);
    return status.WithContext("writing synthetic dataset " + out.string());
  }
  spdlog::info("synth: wrote {} in {:.1f} s", out.string(), write_seconds);
  return Status::Ok();
}

Status RunSynth(const SynthOptions& options, const std::string& out_dir) {
  Timer timer;
  if (out_dir.empty()) return InvalidArgumentError("synth: the output directory is empty");
  bool exists = false;
  // Fail before minutes of generation, not after.
  CPFLOC_RETURN_IF_ERROR(CheckOutputDirectory(NormalisedOutput(out_dir), &exists));
  CPFLOC_ASSIGN_OR_RETURN(SyntheticScene scene, GenerateScene(options));
  spdlog::info("synth: generated {} points, {} images, {} queries in {:.1f} s",
               scene.reconstruction.points3D.size(), scene.reconstruction.images.size(),
               scene.queries.size(), timer.ElapsedSeconds());
  CPFLOC_RETURN_IF_ERROR(WriteSyntheticDataset(scene, options, out_dir));
  spdlog::info("synth: done in {:.1f} s", timer.ElapsedSeconds());
  return Status::Ok();
}

}  // namespace cpfloc::synth
