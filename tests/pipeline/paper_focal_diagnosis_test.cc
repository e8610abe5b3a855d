// Where the `paper` preset's unknown-focal pose error comes from (issue 11, docs/BENCHMARKS.md
// "Paper preset, unknown focal: where the error comes from"). Per query of every shared real
// set: the PFL focal's error against the list focal, the auxiliary pose's error, the final
// pose's error, and the final P3P RANSAC re-run on the *same* geometry-filtered matches
// (LocalizerOptions::record_pose_trace) with the list focal and with the most-inlier
// hypothesis's focal. Then the focal/depth coupling: the final P3P on the same matches with the
// focal set to (1 + delta) x the list focal, delta in -3 % ... +3 %, and the camera centre's
// displacement along the optical axis per % of focal error, against the scene's depth.
//
// What it asserts is the diagnosis, measured (2026-12-17): with the list focal every query of the
// four sets is within (0.25 m, 2 deg) on the same matches the paper preset failed with; and the
// depth shift per % of focal error has the sign and size of the scene depth (a focal too long
// pushes the camera back), so the preset's misses are its focal's, not a pipeline fault.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "geometry/camera_model.h"
#include "geometry/camera_pose.h"
#include "pipeline/auxiliary_pose.h"
#include "pipeline/castle_test_data.h"
#include "pipeline/final_pose.h"
#include "pipeline/principal_focal_length.h"
#include "test_support/datasets.h"

namespace cpfloc::testing {
namespace {

struct DiagnosisCase {
  const char* name;
  const char* map_dataset;
  const char* query_dataset;
};

const DiagnosisCase kSets[] = {
    {"castle", kCastleDataset, kCastleDataset},
    {"castle_p19", kCastleDataset, kCastleP19Dataset},
    {"fountain", kFountainDataset, kFountainDataset},
    {"south_building", kSouthBuildingDataset, kSouthBuildingDataset},
};

PoseError LocalPoseError(const CameraPose& cam_from_local, const Eigen::Vector3d& origin,
                         const ReferencePose& reference) {
  const Eigen::Vector3d translation = cam_from_local.translation - cam_from_local.rotation * origin;
  return ComputePoseError(Eigen::Quaterniond(cam_from_local.rotation).normalized(), translation,
                          reference);
}

// The reference camera's centre and optical axis (world frame).
struct ReferenceAxis {
  Eigen::Vector3d center;
  Eigen::Vector3d axis;
};
ReferenceAxis AxisOf(const ReferencePose& reference) {
  const Eigen::Matrix3d r = reference.cam_from_world_rotation.normalized().toRotationMatrix();
  return {-r.transpose() * reference.cam_from_world_translation, r.row(2).transpose()};
}

// The final P3P of the preset on the traced matches with `focal`; nullopt when it finds no pose.
std::optional<CameraPose> FinalPoseWithFocal(const LocalizationResult& result, double focal,
                                             const PoseStageOptions& options) {
  const PoseStageTrace& t = result.pose_trace;
  auto pose = EstimateFinalPose(t.final_points2d, t.final_points3d, t.final_keypoint_ids, focal, options);
  if (!pose.ok() || !pose->success) return std::nullopt;
  return pose->cam_from_local;
}

// The PFL focal of step 9 re-run on its own QSR selection with the keypoints undistorted (with
// the list camera: the distortion acts on coordinates divided by f, so the list focal only sets
// where it is removed, a second-order effect): how much of the focal error the distortion
// left in the P4Pf input makes. nullopt when the query carries no distortion.
std::optional<double> PflFocalOnSelection(const NamedQuery& query, const LocalizationResult& result,
                                          const PoseStageOptions& options, bool undistort) {
  const QueryIntrinsics& intrinsics = *query.query.intrinsics;
  auto camera = CameraModel::Create(intrinsics.colmap_model_id, static_cast<int>(query.query.image_width),
                                    static_cast<int>(query.query.image_height), intrinsics.params);
  if (!camera.ok() || !camera->has_distortion()) return std::nullopt;
  const PoseStageTrace& t = result.pose_trace;
  std::vector<Eigen::Vector2d> undistorted;
  for (const Eigen::Vector2d& centred : t.auxiliary_points2d) {
    const auto normalized = camera->ImageToNormalized(centred + camera->principal_point());
    if (!normalized) return std::nullopt;
    undistorted.push_back(undistort ? Eigen::Vector2d(*normalized * camera->mean_focal()) : centred);
  }
  const double max_dimension = std::max(query.query.image_width, query.query.image_height);
  const auto aux = EstimateAuxiliaryPose(undistorted, t.auxiliary_points3d, t.auxiliary_keypoint_ids,
                                         std::nullopt, max_dimension, options);
  if (!aux.ok() || !aux->success) return std::nullopt;
  return aux->focal;
}

// Least-squares slope through the origin of y against x.
double SlopeThroughOrigin(const std::vector<double>& x, const std::vector<double>& y) {
  double xy = 0, xx = 0;
  for (size_t i = 0; i < x.size(); ++i) xy += x[i] * y[i], xx += x[i] * x[i];
  return xx > 0 ? xy / xx : 0.0;
}

// The paper preset with an unknown focal and the pose trace, on every query of a set.
struct TracedRun {
  LocalizerOptions options;
  std::vector<NamedQuery> queries;
  std::vector<LocalizationResult> results;
};
void RunTraced(const DiagnosisCase& c, const std::string& map_dir, const std::string& query_dir,
               TracedRun* run) {
  const MapModel* map = GetMapModel(c.map_dataset == kCastleDataset ? "castle" : c.map_dataset, {map_dir});
  ASSERT_NE(map, nullptr);
  run->options = LocalizerOptions::PaperPreset();
  run->options.focal_mode = FocalMode::kUnknown;
  run->options.record_pose_trace = true;
  auto localizer = Localizer::Create(map->model, run->options);
  ASSERT_TRUE(localizer.ok()) << localizer.status().ToString();
  run->queries = LoadQuerySet(query_dir);
  ASSERT_FALSE(run->queries.empty());
  run->results = LocalizeAll(**localizer, run->queries, run->options);
  ASSERT_EQ(run->results.size(), run->queries.size());
}

// Every test of a case starts from the same traced run (skipped, or failed under CI, without
// the data sets).
class PaperFocalDiagnosisTest : public ::testing::TestWithParam<DiagnosisCase> {
 protected:
  void SetUp() override {
    CPFLOC_REQUIRE_DATASET(map_dir, GetParam().map_dataset);
    CPFLOC_REQUIRE_DATASET(query_dir, GetParam().query_dataset);
    query_dir_ = query_dir;
    ASSERT_NO_FATAL_FAILURE(RunTraced(GetParam(), map_dir, query_dir, &run_));
  }

  std::string query_dir_;
  TracedRun run_;
};

TEST_P(PaperFocalDiagnosisTest, TheListFocalOnTheSameMatchesLocalizesEveryQuery) {
  const DiagnosisCase& c = GetParam();
  const LocalizerOptions& options = run_.options;
  const std::vector<NamedQuery>& queries = run_.queries;
  const std::vector<LocalizationResult>& results = run_.results;
  const auto references = LoadReferencePoses(query_dir_);

  std::printf("\n%s, paper preset, unknown focal (errors: position m / rotation deg)\n", c.name);
  std::printf("%-12s %7s %8s %8s %14s %14s %14s %14s %8s %8s %7s\n", "query", "df_pfl%", "df_best%",
              "df_undist%", "aux", "final", "final(list f)", "final(best f)", "m_per_%", "depth_m",
              "matches");
  std::vector<double> slopes_over_depth;
  size_t within_final = 0, within_list = 0;
  for (size_t i = 0; i < queries.size(); ++i) {
    SCOPED_TRACE(queries[i].entry.name);
    const LocalizationResult& r = results[i];
    ASSERT_TRUE(r.success) << r.failure_reason;
    ASSERT_TRUE(r.pose_trace.recorded);
    ASSERT_EQ(r.pose_trace.pfl_hypothesis_poses.size(), r.pose.pfl_hypothesis_focals.size());
    ASSERT_FALSE(r.pose_trace.pfl_hypothesis_poses.empty());
    const ReferencePose& reference = references.at(queries[i].entry.name);
    const double list_focal = queries[i].query.intrinsics->params.at(0);
    const Eigen::Vector3d& origin = r.pose_trace.local_origin;

    const PoseError aux = LocalPoseError(r.pose_trace.auxiliary_cam_from_local, origin, reference);
    const PoseError final_error = ComputePoseError(r, reference);
    // The hypotheses are most inliers first: [0] is the plain-RANSAC choice.
    const double best_focal = r.pose.pfl_hypothesis_focals.front();
    const auto with_list = FinalPoseWithFocal(r, list_focal, options.pose);
    const auto with_best = FinalPoseWithFocal(r, best_focal, options.pose);
    ASSERT_TRUE(with_list.has_value());
    ASSERT_TRUE(with_best.has_value());
    const PoseError list_error = LocalPoseError(*with_list, origin, reference);
    const PoseError best_error = LocalPoseError(*with_best, origin, reference);

    // Coupling: the camera centre's shift along the reference optical axis against the focal
    // error, on the same matches.
    const ReferenceAxis axis = AxisOf(reference);
    std::vector<double> deltas, shifts;
    for (int step = -6; step <= 6; ++step) {
      if (step == 0) continue;
      const double delta = 0.005 * step;
      const auto pose = FinalPoseWithFocal(r, list_focal * (1.0 + delta), options.pose);
      if (!pose) continue;
      const Eigen::Vector3d center = -pose->rotation.transpose() * pose->translation + origin;
      deltas.push_back(100.0 * delta);
      shifts.push_back((center - axis.center).dot(axis.axis));
    }
    // Scene depth: median depth of the traced matches' points in front of the reference camera.
    std::vector<double> depths;
    for (const Eigen::Vector3d& p : r.pose_trace.final_points3d) {
      depths.push_back((p + origin - axis.center).dot(axis.axis));
    }
    const double depth = Median(depths);
    const double slope = SlopeThroughOrigin(deltas, shifts);  // metres per % of focal error
    slopes_over_depth.push_back(slope / (0.01 * depth));

    const double df_pfl = 100.0 * (r.focal_length - list_focal) / list_focal;
    const double df_best = 100.0 * (best_focal - list_focal) / list_focal;
    const auto undistorted_focal = PflFocalOnSelection(queries[i], r, options.pose, /*undistort=*/true);
    const double df_undistorted =
        undistorted_focal ? 100.0 * (*undistorted_focal - list_focal) / list_focal : std::nan("");
    std::printf("%-12s %+7.2f %+8.2f %+8.2f %7.3f/%5.2f %7.3f/%5.2f %7.3f/%5.2f %7.3f/%5.2f %+8.3f %8.1f %7zu\n",
                queries[i].entry.name.c_str(), df_pfl, df_best, df_undistorted, aux.position_m, aux.rotation_deg,
                final_error.position_m, final_error.rotation_deg, list_error.position_m,
                list_error.rotation_deg, best_error.position_m, best_error.rotation_deg, slope, depth,
                r.pose_trace.final_points2d.size());
    const auto within = [](const PoseError& e) { return e.position_m <= 0.25 && e.rotation_deg <= 2.0; };
    within_final += within(final_error);
    within_list += within(list_error);
    // The diagnosis: with the list focal, the same matches give a pose within (0.25 m, 2 deg).
    EXPECT_TRUE(within(list_error)) << list_error.position_m << " m, " << list_error.rotation_deg << " deg";
    // The shift is the focal error times the depth (a longer focal moves the camera back),
    // within a factor of 2 either way.
    EXPECT_LT(slope, 0.0);
    EXPECT_GT(-slope, 0.5 * 0.01 * depth);
    EXPECT_LT(-slope, 2.0 * 0.01 * depth);
  }
  std::printf("within (0.25 m, 2 deg): preset %zu / %zu, same matches with the list focal %zu / %zu; "
              "depth shift per focal error / depth: median %.2f\n",
              within_final, queries.size(), within_list, queries.size(), -Median(slopes_over_depth));
}

// The PFL focal is a random variable (RANSAC's samples): its error over seeds, with the QSR
// selection as step 9 sees it (distorted) and undistorted. The mean shift between the two is the
// bias the uncorrected distortion puts into P4Pf; the spread is PFL's own.
TEST_P(PaperFocalDiagnosisTest, PflFocalErrorOverSeedsWithAndWithoutTheDistortion) {
  const DiagnosisCase& c = GetParam();
  const LocalizerOptions& options = run_.options;
  const std::vector<NamedQuery>& queries = run_.queries;
  const std::vector<LocalizationResult>& results = run_.results;
  constexpr int kSeeds = 8;
  std::vector<double> distorted_all, undistorted_all;
  std::printf("\n%s: PFL focal error %% over %d seeds: distorted mean / sd, undistorted mean / sd\n", c.name, kSeeds);
  for (size_t i = 0; i < queries.size(); ++i) {
    ASSERT_TRUE(results[i].success);
    const double list_focal = queries[i].query.intrinsics->params.at(0);
    std::vector<double> d, u;
    PoseStageOptions pose = options.pose;
    for (int seed = 0; seed < kSeeds; ++seed) {
      pose.ransac_seed = 1000 + seed;
      const auto fd = PflFocalOnSelection(queries[i], results[i], pose, false);
      const auto fu = PflFocalOnSelection(queries[i], results[i], pose, true);
      if (!fd || !fu) continue;
      d.push_back(100.0 * (*fd - list_focal) / list_focal);
      u.push_back(100.0 * (*fu - list_focal) / list_focal);
    }
    const auto mean = [](const std::vector<double>& v) {
      double m = 0;
      for (double x : v) m += x;
      return v.empty() ? 0.0 : m / v.size();
    };
    const auto sd = [&](const std::vector<double>& v) {
      double m = mean(v), q = 0;
      for (double x : v) q += (x - m) * (x - m);
      return v.size() < 2 ? 0.0 : std::sqrt(q / (v.size() - 1));
    };
    std::printf("%-12s %+6.2f / %4.2f   %+6.2f / %4.2f\n", queries[i].entry.name.c_str(), mean(d), sd(d),
                mean(u), sd(u));
    distorted_all.insert(distorted_all.end(), d.begin(), d.end());
    undistorted_all.insert(undistorted_all.end(), u.begin(), u.end());
  }
  std::vector<double> abs_d, abs_u;
  for (double x : distorted_all) abs_d.push_back(std::abs(x));
  for (double x : undistorted_all) abs_u.push_back(std::abs(x));
  std::printf("%s: median |focal error| distorted %.2f %%, undistorted %.2f %%; median signed %+.2f / %+.2f %%\n",
              c.name, Median(abs_d), Median(abs_u), Median(distorted_all), Median(undistorted_all));
}

// The fix of issue 11 (PoseStageOptions::pfl_undistort_selection): with an unknown focal and the
// request's distortion, step 9 runs again on its selection undistorted with the first pass's f.
// On south_building (k = -0.02, the only set with a distortion that matters) P4Pf on distorted
// keypoints puts a bias into the PFL focal; measured (2026-12-17) median signed error over the 32
// queries -0.35 % in one pass, -0.1 % with the second.
TEST(PaperFocalUndistortionTest, SecondPassOnUndistortedKeypointsRemovesTheFocalBias) {
  CPFLOC_REQUIRE_DATASET(dir, kSouthBuildingDataset);
  const MapModel* map = GetMapModel(kSouthBuildingDataset, {dir});
  ASSERT_NE(map, nullptr);
  LocalizerOptions options = LocalizerOptions::PaperPreset();
  options.focal_mode = FocalMode::kUnknown;
  auto localizer = Localizer::Create(map->model, options);
  ASSERT_TRUE(localizer.ok()) << localizer.status().ToString();
  const std::vector<NamedQuery> queries = LoadQuerySet(dir);
  ASSERT_EQ(queries.size(), 32u);
  const auto signed_focal_errors = [&](const LocalizerOptions& o, bool expect_second_pass) {
    const auto results = LocalizeAll(**localizer, queries, o);
    std::vector<double> errors;
    for (size_t i = 0; i < results.size(); ++i) {
      EXPECT_TRUE(results[i].success) << queries[i].entry.name;
      EXPECT_EQ(results[i].pose.auxiliary_undistorted, expect_second_pass) << queries[i].entry.name;
      const double list_focal = queries[i].query.intrinsics->params.at(0);
      errors.push_back(100.0 * (results[i].focal_length - list_focal) / list_focal);
    }
    return errors;
  };
  LocalizerOptions one_pass = options;
  one_pass.pose.pfl_undistort_selection = false;
  const std::vector<double> before = signed_focal_errors(one_pass, false);
  const std::vector<double> after = signed_focal_errors(options, true);
  std::printf("south_building PFL focal error, median signed: one pass on distorted keypoints %+.2f %%, "
              "second pass undistorted %+.2f %%\n", Median(before), Median(after));
  EXPECT_LT(Median(before), -0.2);  // the bias the fix removes
  EXPECT_LT(std::abs(Median(after)), 0.2);
}

std::string SetName(const ::testing::TestParamInfo<DiagnosisCase>& info) { return info.param.name; }

INSTANTIATE_TEST_SUITE_P(RealSets, PaperFocalDiagnosisTest, ::testing::ValuesIn(kSets), SetName);

}  // namespace
}  // namespace cpfloc::testing
