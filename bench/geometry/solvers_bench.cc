// Timings of the minimal solvers (ours, and OpenGV's P3P beside ours; P4Pf by both quadric
// methods), of RANSAC on 100 correspondences with 50% outliers, and of the final pose refinement.
#include <algorithm>
#include <random>
#include <vector>

#include <benchmark/benchmark.h>
#include <opengv/absolute_pose/CentralAbsoluteAdapter.hpp>
#include <opengv/absolute_pose/methods.hpp>

#include "geometry/absolute_pose_estimators.h"
#include "geometry/pose_refinement.h"
#include "geometry/solvers/p3p.h"
#include "geometry/solvers/p4pf.h"
#include "geometry/synthetic.h"

namespace cpfloc {
namespace {

using testing::Project;
using testing::RandomPose;
using testing::RandomVisiblePoint;

constexpr int kNumProblems = 256;

void BM_P3P(benchmark::State& state) {
  std::mt19937_64 rng(1);
  std::vector<std::array<Eigen::Vector3d, 3>> bearings(kNumProblems), points(kNumProblems);
  for (int p = 0; p < kNumProblems; ++p) {
    const CameraPose truth = RandomPose(rng);
    for (int i = 0; i < 3; ++i) {
      points[p][i] = RandomVisiblePoint(truth, 0.6, rng);
      bearings[p][i] = truth.Transform(points[p][i]).normalized();
    }
  }
  std::vector<CameraPose> poses;
  poses.reserve(4);
  int p = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(SolveP3P(bearings[p].data(), points[p].data(), &poses));
    p = (p + 1) % kNumProblems;
  }
}
BENCHMARK(BM_P3P);

// OpenGV's P3P solvers on the same problems (solutions include non-solving ones, see
// tests/geometry/opengv_oracle_test.cc).
template <bool kGao>
void BM_P3P_OpenGv(benchmark::State& state) {
  std::mt19937_64 rng(1);
  std::vector<opengv::absolute_pose::CentralAbsoluteAdapter> adapters;
  std::vector<opengv::bearingVectors_t> bearings(kNumProblems);
  std::vector<opengv::points_t> points(kNumProblems);
  for (int p = 0; p < kNumProblems; ++p) {
    const CameraPose truth = RandomPose(rng);
    for (int i = 0; i < 3; ++i) {
      points[p].push_back(RandomVisiblePoint(truth, 0.6, rng));
      bearings[p].push_back(truth.Transform(points[p].back()).normalized());
    }
  }
  for (int p = 0; p < kNumProblems; ++p) adapters.emplace_back(bearings[p], points[p]);
  int p = 0;
  for (auto _ : state) {
    if constexpr (kGao) {
      benchmark::DoNotOptimize(opengv::absolute_pose::p3p_gao(adapters[p]));
    } else {
      benchmark::DoNotOptimize(opengv::absolute_pose::p3p_kneip(adapters[p]));
    }
    p = (p + 1) % kNumProblems;
  }
}
BENCHMARK(BM_P3P_OpenGv<false>)->Name("BM_P3P_OpenGvKneip");
BENCHMARK(BM_P3P_OpenGv<true>)->Name("BM_P3P_OpenGvGao");

// What a P3P solver costs RANSAC per sample: solve, then score every returned pose on 100
// correspondences (reprojection error < 4 px at f = 1000). OpenGV's Kneip returns poses that do
// not solve the sample (tests/geometry/opengv_oracle_test.cc); RANSAC cannot tell and scores them.
template <bool kKneip>
void BM_P3PSolveAndScore(benchmark::State& state) {
  constexpr int kPoints = 100;
  std::mt19937_64 rng(4);
  std::vector<std::vector<Eigen::Vector3d>> points(kNumProblems);
  std::vector<std::vector<Eigen::Vector2d>> pixels(kNumProblems);
  std::vector<opengv::bearingVectors_t> bearings(kNumProblems);
  for (int p = 0; p < kNumProblems; ++p) {
    const CameraPose truth = RandomPose(rng);
    for (int i = 0; i < kPoints; ++i) {
      points[p].push_back(RandomVisiblePoint(truth, 0.6, rng));
      pixels[p].push_back(Project(truth, 1000.0, points[p].back()));
      if (i < 3) bearings[p].push_back(truth.Transform(points[p].back()).normalized());
    }
  }
  std::vector<opengv::points_t> samples(kNumProblems);
  std::vector<opengv::absolute_pose::CentralAbsoluteAdapter> adapters;
  for (int p = 0; p < kNumProblems; ++p) samples[p].assign(points[p].begin(), points[p].begin() + 3);
  for (int p = 0; p < kNumProblems; ++p) adapters.emplace_back(bearings[p], samples[p]);
  std::vector<CameraPose> poses;
  poses.reserve(8);
  size_t num_poses = 0, num_solves = 0;
  int p = 0;
  for (auto _ : state) {
    poses.clear();
    if constexpr (kKneip) {
      for (const auto& t : opengv::absolute_pose::p3p_kneip(adapters[p])) {
        CameraPose pose;
        pose.rotation = t.block<3, 3>(0, 0).transpose();
        pose.translation = -pose.rotation * t.col(3);
        poses.push_back(pose);
      }
    } else {
      SolveP3P(bearings[p].data(), samples[p].data(), &poses);
    }
    int inliers = 0;
    for (const CameraPose& pose : poses) {
      for (int i = 0; i < kPoints; ++i) {
        const Eigen::Vector3d x = pose.Transform(points[p][i]);
        inliers += x.z() > 0.0 && (1000.0 * x.head<2>() / x.z() - pixels[p][i]).squaredNorm() < 16.0;
      }
    }
    benchmark::DoNotOptimize(inliers);
    num_poses += poses.size();
    ++num_solves;
    p = (p + 1) % kNumProblems;
  }
  state.counters["poses_per_sample"] = static_cast<double>(num_poses) / std::max<size_t>(1, num_solves);
}
BENCHMARK(BM_P3PSolveAndScore<false>)->Name("BM_P3PSolveAndScore_Ours");
BENCHMARK(BM_P3PSolveAndScore<true>)->Name("BM_P3PSolveAndScore_OpenGvKneip");

void BM_P4Pf(benchmark::State& state) {
  std::mt19937_64 rng(2);
  std::vector<std::array<Eigen::Vector2d, 4>> points2d(kNumProblems);
  std::vector<std::array<Eigen::Vector3d, 4>> points3d(kNumProblems);
  for (int p = 0; p < kNumProblems; ++p) {
    const CameraPose truth = RandomPose(rng);
    for (int i = 0; i < 4; ++i) {
      points3d[p][i] = RandomVisiblePoint(truth, 0.6, rng);
      points2d[p][i] = Project(truth, 1000.0, points3d[p][i]);
    }
  }
  std::vector<CameraPose> poses;
  std::vector<double> focals;
  poses.reserve(8);
  focals.reserve(8);
  P4PfOptions options;
  options.method = state.range(0) == 0 ? P4PfMethod::kHiddenVariable : P4PfMethod::kMacaulay;
  state.SetLabel(state.range(0) == 0 ? "hidden variable" : "Macaulay");
  int p = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(SolveP4Pf(points2d[p].data(), points3d[p].data(), options, &poses, &focals));
    p = (p + 1) % kNumProblems;
  }
}
BENCHMARK(BM_P4Pf)->Arg(0)->Arg(1);

struct Data {
  std::vector<Eigen::Vector2d> points2d;
  std::vector<Eigen::Vector3d> points3d;
};

Data MakeData(size_t num, double outlier_ratio) {
  std::mt19937_64 rng(3);
  std::normal_distribution<double> noise(0.0, 1.0);
  std::uniform_real_distribution<double> image(-600.0, 600.0), unit(0.0, 1.0);
  const CameraPose truth = RandomPose(rng);
  Data data;
  for (size_t i = 0; i < num; ++i) {
    data.points3d.push_back(RandomVisiblePoint(truth, 0.6, rng));
    data.points2d.push_back(unit(rng) < outlier_ratio
                                ? Eigen::Vector2d(image(rng), image(rng))
                                : Project(truth, 1000.0, data.points3d.back()) +
                                      Eigen::Vector2d(noise(rng), noise(rng)));
  }
  return data;
}

// Fixed 1000 iterations (min_iterations = max_iterations) as in the paper, and adaptive.
void BM_RansacP3P(benchmark::State& state) {
  const Data data = MakeData(100, 0.5);
  RansacOptions options;
  options.min_iterations = state.range(0) ? 1000 : 0;
  options.enable_local_optimization = state.range(1);
  size_t iterations = 0;
  for (auto _ : state) {
    const auto result = EstimateAbsolutePose(data.points2d, data.points3d, 1000.0, options, 4.0);
    iterations = result->stats.iterations;
    benchmark::DoNotOptimize(result->num_inliers);
  }
  state.counters["ransac_iterations"] = static_cast<double>(iterations);
}
BENCHMARK(BM_RansacP3P)->Args({1, 0})->Args({0, 0})->Args({0, 1})->Unit(benchmark::kMicrosecond);

void BM_RansacP4Pf(benchmark::State& state) {
  const Data data = MakeData(100, 0.5);
  RansacOptions options;
  options.min_iterations = state.range(0) ? 1000 : 0;
  options.enable_local_optimization = state.range(1);
  options.num_hypotheses_to_keep = 10;
  P4PfOptions p4pf;
  p4pf.min_focal = 100.0;
  p4pf.max_focal = 10000.0;
  size_t iterations = 0;
  for (auto _ : state) {
    const auto result = EstimateAbsolutePoseUnknownFocal(data.points2d, data.points3d, p4pf, options, 10.0);
    iterations = result->stats.iterations;
    benchmark::DoNotOptimize(result->num_inliers);
  }
  state.counters["ransac_iterations"] = static_cast<double>(iterations);
}
BENCHMARK(BM_RansacP4Pf)->Args({1, 0})->Args({0, 0})->Args({0, 1})->Unit(benchmark::kMicrosecond);
// The final refinement on 1,500 correspondences (5 % outliers, 0.7 px noise) from a pose a few
// millimetres and 0.17 degrees off; arg: refine the focal too (started 1 % off).
void BM_RefinePose(benchmark::State& state) {
  const bool refine_focal = state.range(0) != 0;
  std::mt19937_64 rng(5);
  std::normal_distribution<double> noise(0.0, 0.7);
  std::uniform_real_distribution<double> image(-700.0, 700.0);
  const CameraPose truth = RandomPose(rng);
  std::vector<Eigen::Vector2d> points2d;
  std::vector<Eigen::Vector3d> points3d;
  for (int i = 0; i < 1500; ++i) {
    points3d.push_back(RandomVisiblePoint(truth, 0.5, rng));
    points2d.push_back(i % 20 == 0 ? Eigen::Vector2d(image(rng), image(rng))
                                   : Project(truth, 1435.0, points3d.back()) +
                                         Eigen::Vector2d(noise(rng), noise(rng)));
  }
  CameraPose start = truth;
  start.rotation = Eigen::AngleAxisd(0.003, Eigen::Vector3d(1, 2, 3).normalized()) * truth.rotation;
  start.translation += Eigen::Vector3d(0.01, -0.01, 0.02);
  PoseRefinementOptions options;
  options.refine_focal = refine_focal;
  int iterations = 0;
  for (auto _ : state) {
    CameraPose pose = start;
    double focal = refine_focal ? 1435.0 * 1.01 : 1435.0;
    const PoseRefinementSummary summary = RefinePose(points2d, points3d, {}, options, &pose, &focal);
    iterations = summary.iterations;
    benchmark::DoNotOptimize(summary);
  }
  state.counters["iterations"] = iterations;
}
BENCHMARK(BM_RefinePose)->Arg(0)->Arg(1)->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace cpfloc

BENCHMARK_MAIN();
