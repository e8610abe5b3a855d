#include "pipeline/castle_test_data.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>

#include "build/model_builder.h"
#include "colmap/pose_file.h"
#include "features/query_source.h"
#include "test_support/datasets.h"

namespace cpfloc::testing {
namespace {

// The model file is cached in CPFLOC_TEST_CACHE_DIR (a folder of the build tree), keyed by the
// dataset paths and this test binary's size and mtime: ctest runs every test in its own process,
// and building once per binary instead of once per test keeps the suite fast. The builder is
// linked into the binary, so a changed builder means a new key. Without the cache dir, the model
// goes to a temp dir removed at exit.
struct MapModelHolder {
  std::string temp_dir;
  MapModel map;
  bool ok = false;
  MapModelHolder() = default;
  MapModelHolder(const MapModelHolder&) = delete;
  MapModelHolder& operator=(const MapModelHolder&) = delete;
  ~MapModelHolder() {
    map.model.reset();
    std::error_code ec;
    if (!temp_dir.empty()) std::filesystem::remove_all(temp_dir, ec);
  }
};

std::string CacheKey(const std::string& name, const std::vector<std::string>& dataset_dirs) {
  std::error_code ec;
  const auto exe = std::filesystem::read_symlink("/proc/self/exe", ec);
  if (ec) return "";
  const auto size = std::filesystem::file_size(exe, ec);
  if (ec) return "";
  const auto mtime = std::filesystem::last_write_time(exe, ec).time_since_epoch().count();
  if (ec) return "";
  std::string dirs;
  for (const auto& dir : dataset_dirs) dirs += dir + "|";
  const size_t hash = std::hash<std::string>()(dirs + exe.string() + "|" + std::to_string(size) +
                                               "|" + std::to_string(mtime));
  char suffix[32];
  std::snprintf(suffix, sizeof(suffix), "-%016zx.cpfm", hash);
  return name + suffix;
}

std::shared_ptr<const Model> OpenModel(const std::string& path, bool verify_checksums) {
  ModelOpenOptions open_options;
  open_options.verify_checksums = verify_checksums;
  auto model = Model::Open(path, open_options);
  return model.ok() ? std::move(model).value() : nullptr;
}

void BuildMapModel(const std::string& name, const std::vector<std::string>& dataset_dirs,
                   const MapBuildOverrides& overrides, MapModelHolder* holder) {
  namespace fs = std::filesystem;
#ifdef CPFLOC_TEST_CACHE_DIR
  const std::string cache_dir = CPFLOC_TEST_CACHE_DIR;
#else
  const std::string cache_dir;
#endif
  const std::string key = cache_dir.empty() ? "" : CacheKey(name, dataset_dirs);
  std::error_code ec;
  std::string final_path;
  if (!key.empty() && (fs::create_directories(cache_dir, ec), fs::is_directory(cache_dir, ec))) {
    final_path = (fs::path(cache_dir) / key).string();
    if (auto cached = OpenModel(final_path, /*verify_checksums=*/true)) {
      holder->map = {final_path, std::move(cached)};
      holder->ok = true;
      return;
    }
  }
  holder->temp_dir = MakeTempDir("cpfloc-pipeline-" + name);
  BuildOptions options;
  options.sparse_dir = dataset_dirs.at(0) + "/map";
  options.database_path = dataset_dirs.at(0) + "/map/database.db";
  for (size_t k = 1; k < dataset_dirs.size(); ++k) {
    options.more_reconstructions.push_back({dataset_dirs[k] + "/map", dataset_dirs[k] + "/map/database.db"});
  }
  options.out_path = holder->temp_dir + "/" + name + ".cpfm";
  if (overrides.descriptors_per_word != 0) options.descriptors_per_word = overrides.descriptors_per_word;
  const auto report = BuildModel(options);
  if (!report.ok()) {
    ADD_FAILURE() << "building the " << name << " model: " << report.status().ToString();
    return;
  }
  std::string path = options.out_path;
  if (!final_path.empty()) {
    // Drop the models of older binaries, then publish ours atomically (a concurrent process
    // building the same key writes the same bytes).
    for (const auto& old : fs::directory_iterator(cache_dir, ec)) {
      const std::string file = old.path().filename().string();
      if (file.rfind(name + "-", 0) == 0 && file != key) fs::remove(old.path(), ec);
    }
    const std::string staged = final_path + "." + fs::path(holder->temp_dir).filename().string();
    fs::copy_file(options.out_path, staged, fs::copy_options::overwrite_existing, ec);
    if (!ec) fs::rename(staged, final_path, ec);
    if (!ec) path = final_path;
    fs::remove(staged, ec);
  }
  auto model = OpenModel(path, /*verify_checksums=*/false);
  if (model == nullptr) {
    ADD_FAILURE() << "cannot open the " << name << " model " << path;
    return;
  }
  holder->map = {path, std::move(model)};
  holder->ok = true;
}

}  // namespace

const MapModel* GetMapModel(const std::string& name, const std::vector<std::string>& dataset_dirs,
                            const MapBuildOverrides& overrides) {
  static std::map<std::string, MapModelHolder> holders;
  const auto [it, inserted] = holders.try_emplace(name);
  if (inserted) BuildMapModel(name, dataset_dirs, overrides, &it->second);
  return it->second.ok ? &it->second.map : nullptr;
}

const CastleModel* GetCastleModel(const std::string& castle_dir) {
  return GetMapModel("castle", {castle_dir});
}

std::vector<NamedQuery> LoadQuerySet(const std::string& dataset_dir,
                                     const std::string& features_path) {
  const std::string features =
      features_path.empty() ? dataset_dir + "/queries/query_features.db" : features_path;
  auto entries = colmap::ReadQueryList(dataset_dir + "/queries/queries_with_intrinsics.txt");
  if (!entries.ok()) {
    ADD_FAILURE() << entries.status().ToString();
    return {};
  }
  auto source = QuerySource::Open(features);
  if (!source.ok()) {
    ADD_FAILURE() << source.status().ToString();
    return {};
  }
  std::vector<NamedQuery> queries;
  for (const auto& entry : *entries) {
    auto query = (*source)->Load(entry);
    if (!query.ok()) {
      ADD_FAILURE() << entry.name << ": " << query.status().ToString();
      return {};
    }
    queries.push_back({entry, std::move(query).value()});
  }
  return queries;
}

std::map<std::string, ReferencePose> LoadReferencePoses(const std::string& dataset_dir) {
  auto poses = colmap::ReadPoseFile(dataset_dir + "/queries/reference_poses.txt");
  if (!poses.ok()) {
    ADD_FAILURE() << poses.status().ToString();
    return {};
  }
  std::map<std::string, ReferencePose> references;
  for (const auto& pose : *poses) {
    references[pose.name] = {pose.cam_from_world_rotation, pose.cam_from_world_translation};
  }
  return references;
}

PoseError ComputePoseError(const Eigen::Quaterniond& rotation, const Eigen::Vector3d& translation,
                           const ReferencePose& reference) {
  const Eigen::Quaterniond q_est = rotation.normalized();
  const Eigen::Quaterniond q_ref = reference.cam_from_world_rotation.normalized();
  const Eigen::Vector3d centre_est = -(q_est.toRotationMatrix().transpose() * translation);
  const Eigen::Vector3d centre_ref =
      -(q_ref.toRotationMatrix().transpose() * reference.cam_from_world_translation);
  // q and -q are the same rotation: the angle between them uses |<q_est, q_ref>|.
  const double dot = std::min(1.0, std::abs(q_est.coeffs().dot(q_ref.coeffs())));
  PoseError error;
  error.position_m = (centre_est - centre_ref).norm();
  error.rotation_deg = 2.0 * std::acos(dot) * 180.0 / M_PI;
  return error;
}

PoseError ComputePoseError(const LocalizationResult& result, const ReferencePose& reference) {
  return ComputePoseError(result.cam_from_world_rotation, result.cam_from_world_translation,
                          reference);
}

double Median(std::vector<double> values) {
  if (values.empty()) return std::numeric_limits<double>::quiet_NaN();
  std::sort(values.begin(), values.end());
  const size_t n = values.size();
  return n % 2 == 1 ? values[n / 2] : 0.5 * (values[n / 2 - 1] + values[n / 2]);
}

std::vector<LocalizationResult> LocalizeAll(const Localizer& localizer,
                                            const std::vector<NamedQuery>& queries,
                                            const LocalizerOptions& options) {
  std::vector<LocalizationResult> results;
  for (const auto& q : queries) {
    auto result = localizer.Localize(q.query.view(), options);
    if (!result.ok()) {
      ADD_FAILURE() << q.entry.name << ": " << result.status().ToString();
      results.emplace_back();
      continue;
    }
    results.push_back(std::move(result).value());
  }
  return results;
}

std::vector<PoseError> EvaluateAndPrint(const std::string& label,
                                        const std::vector<NamedQuery>& queries,
                                        const std::vector<LocalizationResult>& results,
                                        const std::map<std::string, ReferencePose>& references) {
  constexpr double kInf = std::numeric_limits<double>::infinity();
  std::vector<PoseError> errors;
  std::vector<double> positions;
  std::printf("[%s]\n", label.c_str());
  for (size_t i = 0; i < queries.size(); ++i) {
    const std::string& name = queries[i].entry.name;
    const auto reference = references.find(name);
    PoseError error{kInf, kInf};
    if (i < results.size() && results[i].success && reference != references.end()) {
      error = ComputePoseError(results[i], reference->second);
    }
    if (reference == references.end()) ADD_FAILURE() << "no reference pose for " << name;
    errors.push_back(error);
    positions.push_back(error.position_m);
    if (i < results.size()) {
      const auto& r = results[i];
      std::printf("  %-14s %s pos %8.4f m  rot %7.4f deg  inliers %5zu  f %8.2f  %.1f ms%s%s\n",
                  name.c_str(), r.success ? "ok    " : "FAILED", error.position_m,
                  error.rotation_deg, r.num_inliers, r.focal_length, r.pose.total_ms,
                  r.success ? "" : "  ", r.failure_reason.c_str());
    }
  }
  std::printf("  median position error %.4f m\n", Median(positions));
  return errors;
}

void CastleTest::SetUp() {
  CPFLOC_REQUIRE_DATASET(castle_dir, kCastleDataset);
  castle_dir_ = castle_dir;
  castle_ = GetCastleModel(castle_dir_);
  ASSERT_NE(castle_, nullptr);
  auto localizer = Localizer::Create(castle_->model);
  ASSERT_TRUE(localizer.ok()) << localizer.status().ToString();
  localizer_ = std::move(localizer).value();
  queries_ = LoadQuerySet(castle_dir_);
  ASSERT_EQ(queries_.size(), 6u);
  references_ = LoadReferencePoses(castle_dir_);
  ASSERT_EQ(references_.size(), 6u);
}

}  // namespace cpfloc::testing
