#include "geometry/solvers/p4pf.h"

#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "geometry/synthetic.h"

namespace cpfloc {
namespace {

using testing::Project;
using testing::RandomPose;
using testing::RandomVisiblePoint;

struct Problem {
  CameraPose truth;
  double focal = 0.0;
  Eigen::Vector3d points3d[4];
  Eigen::Vector2d points2d[4];
};

Problem RandomProblem(std::mt19937_64& rng, double noise_pixels = 0.0) {
  std::uniform_real_distribution<double> focal(300.0, 3000.0);
  std::normal_distribution<double> noise(0.0, 1.0);
  Problem problem;
  problem.truth = RandomPose(rng);
  problem.focal = focal(rng);
  for (int i = 0; i < 4; ++i) {
    problem.points3d[i] = RandomVisiblePoint(problem.truth, 0.6, rng);
    problem.points2d[i] = Project(problem.truth, problem.focal, problem.points3d[i]) +
                          noise_pixels * Eigen::Vector2d(noise(rng), noise(rng));
  }
  return problem;
}

// Best (pose error, focal relative error) over the returned solutions; pose error is the max of
// the rotation Frobenius error and the relative translation error.
std::pair<double, double> BestError(const Problem& problem, const std::vector<CameraPose>& poses,
                                    const std::vector<double>& focals) {
  double best_pose = 1e100, best_focal = 1e100, best_combined = 1e100;
  for (size_t s = 0; s < poses.size(); ++s) {
    const double rotation_error = (poses[s].rotation - problem.truth.rotation).norm();
    const double translation_error = (poses[s].translation - problem.truth.translation).norm() /
                                     std::max(1.0, problem.truth.translation.norm());
    const double pose_error = std::max(rotation_error, translation_error);
    const double focal_error = std::abs(focals[s] - problem.focal) / problem.focal;
    if (std::max(pose_error, focal_error) < best_combined) {
      best_combined = std::max(pose_error, focal_error);
      best_pose = pose_error;
      best_focal = focal_error;
    }
  }
  return {best_pose, best_focal};
}

class P4PfMethodTest : public ::testing::TestWithParam<P4PfMethod> {};

TEST_P(P4PfMethodTest, RecoversTruePoseAndFocalOnRandomExactProblems) {
  std::mt19937_64 rng(1234);
  constexpr int kTrials = 2000;
  P4PfOptions options;
  options.method = GetParam();
  std::vector<CameraPose> poses;
  std::vector<double> focals;
  int found = 0;
  double worst = 0.0;
  for (int trial = 0; trial < kTrials; ++trial) {
    const Problem problem = RandomProblem(rng);
    const int n = SolveP4Pf(problem.points2d, problem.points3d, options, &poses, &focals);
    ASSERT_EQ(n, static_cast<int>(poses.size()));
    ASSERT_EQ(poses.size(), focals.size());
    for (size_t s = 0; s < poses.size(); ++s) {
      ASSERT_TRUE(poses[s].rotation.allFinite() && poses[s].translation.allFinite());
      ASSERT_TRUE(std::isfinite(focals[s]));
      EXPECT_NEAR(poses[s].rotation.determinant(), 1.0, 1e-9);
    }
    const auto [pose_error, focal_error] = BestError(problem, poses, focals);
    if (pose_error <= 1e-6 && focal_error <= 1e-6) ++found;
    else worst = std::max(worst, std::max(pose_error, focal_error));
  }
  std::printf("P4Pf: true pose and focal found (rel err <= 1e-6) in %d / %d problems, worst miss %g\n",
              found, kTrials, worst);
  EXPECT_GE(found, kTrials * 999 / 1000) << "worst miss " << worst;
}

TEST_P(P4PfMethodTest, HandlesPlanarScenes) {
  std::mt19937_64 rng(99);
  constexpr int kTrials = 500;
  P4PfOptions options;
  options.method = GetParam();
  std::vector<CameraPose> poses;
  std::vector<double> focals;
  int found = 0;
  for (int trial = 0; trial < kTrials; ++trial) {
    Problem problem = RandomProblem(rng);
    // Put the points on the world plane through the first three.
    const Eigen::Vector3d normal =
        (problem.points3d[1] - problem.points3d[0]).cross(problem.points3d[2] - problem.points3d[0]).normalized();
    problem.points3d[3] -= normal * normal.dot(problem.points3d[3] - problem.points3d[0]);
    for (int i = 0; i < 4; ++i) problem.points2d[i] = Project(problem.truth, problem.focal, problem.points3d[i]);
    SolveP4Pf(problem.points2d, problem.points3d, options, &poses, &focals);
    for (size_t s = 0; s < poses.size(); ++s) {
      ASSERT_TRUE(poses[s].rotation.allFinite() && poses[s].translation.allFinite());
      ASSERT_TRUE(std::isfinite(focals[s]));
    }
    const auto [pose_error, focal_error] = BestError(problem, poses, focals);
    if (pose_error <= 1e-6 && focal_error <= 1e-6) ++found;
  }
  std::printf("P4Pf planar: true pose and focal found in %d / %d problems\n", found, kTrials);
  EXPECT_GE(found, kTrials * 99 / 100);
}

TEST_P(P4PfMethodTest, ErrorGrowsSmoothlyWithPixelNoise) {
  P4PfOptions options;
  options.method = GetParam();
  std::vector<CameraPose> poses;
  std::vector<double> focals;
  const double noise_levels[] = {0.0, 0.1, 0.5, 1.0, 2.0};
  std::vector<double> median_focal_errors;
  for (const double noise : noise_levels) {
    std::mt19937_64 rng(555);
    std::vector<double> focal_errors;
    int solved = 0;
    constexpr int kTrials = 400;
    for (int trial = 0; trial < kTrials; ++trial) {
      const Problem problem = RandomProblem(rng, noise);
      SolveP4Pf(problem.points2d, problem.points3d, options, &poses, &focals);
      if (poses.empty()) continue;
      ++solved;
      focal_errors.push_back(BestError(problem, poses, focals).second);
    }
    ASSERT_FALSE(focal_errors.empty());
    std::nth_element(focal_errors.begin(), focal_errors.begin() + focal_errors.size() / 2,
                     focal_errors.end());
    median_focal_errors.push_back(focal_errors[focal_errors.size() / 2]);
    std::printf("P4Pf noise %.1f px: solved %d / %d, median focal rel err %.2e\n", noise, solved,
                kTrials, median_focal_errors.back());
    EXPECT_GE(solved, kTrials * 9 / 10) << "noise " << noise;
  }
  EXPECT_LT(median_focal_errors[0], 1e-9);
  for (size_t i = 1; i < median_focal_errors.size(); ++i) {
    EXPECT_GT(median_focal_errors[i], median_focal_errors[i - 1]);
    // Roughly linear growth: doubling the noise must not explode the error.
    const double noise_ratio = noise_levels[i] / std::max(noise_levels[i - 1], 0.05);
    if (i > 1) {
      EXPECT_LT(median_focal_errors[i] / median_focal_errors[i - 1], 3.0 * noise_ratio);
    }
  }
  EXPECT_LT(median_focal_errors.back(), 0.1);
}

TEST_P(P4PfMethodTest, DegenerateSamplesGiveNoSolutions) {
  P4PfOptions options;
  options.method = GetParam();
  std::vector<CameraPose> poses;
  std::vector<double> focals;
  std::mt19937_64 rng(3);
  const Problem base = RandomProblem(rng);

  Problem coincident = base;
  coincident.points3d[1] = coincident.points3d[0];
  coincident.points2d[1] = coincident.points2d[0];
  EXPECT_EQ(SolveP4Pf(coincident.points2d, coincident.points3d, options, &poses, &focals), 0);
  EXPECT_TRUE(poses.empty() && focals.empty());

  Problem collinear = base;
  for (int i = 0; i < 4; ++i) {
    collinear.points3d[i] = base.points3d[0] + 0.3 * i * (base.points3d[1] - base.points3d[0]);
    collinear.points2d[i] = Project(base.truth, base.focal, collinear.points3d[i]);
  }
  EXPECT_EQ(SolveP4Pf(collinear.points2d, collinear.points3d, options, &poses, &focals), 0);

  Problem collinear_image = base;
  for (int i = 0; i < 4; ++i) collinear_image.points2d[i] = Eigen::Vector2d(10.0 * i, 5.0 * i + 1.0);
  EXPECT_EQ(SolveP4Pf(collinear_image.points2d, collinear_image.points3d, options, &poses, &focals), 0);

  Problem with_nan = base;
  with_nan.points2d[2].x() = std::nan("");
  EXPECT_EQ(SolveP4Pf(with_nan.points2d, with_nan.points3d, options, &poses, &focals), 0);

  Problem all_zero = base;
  for (int i = 0; i < 4; ++i) all_zero.points2d[i].setZero();
  EXPECT_EQ(SolveP4Pf(all_zero.points2d, all_zero.points3d, options, &poses, &focals), 0);
}

TEST(P4PfTest, FocalRangeFiltersSolutions) {
  std::mt19937_64 rng(11);
  std::vector<CameraPose> poses;
  std::vector<double> focals;
  int problems_with_others = 0;
  for (int trial = 0; trial < 50; ++trial) {
    const Problem problem = RandomProblem(rng);
    // Unrestricted: the truth and possibly other solutions.
    std::vector<CameraPose> all_poses;
    std::vector<double> all_focals;
    ASSERT_GE(SolveP4Pf(problem.points2d, problem.points3d, P4PfOptions(), &all_poses, &all_focals), 1);
    ASSERT_LE(BestError(problem, all_poses, all_focals).second, 1e-6);
    // A range around the truth keeps it: something must come back.
    P4PfOptions around;
    around.min_focal = problem.focal * 0.9;
    around.max_focal = problem.focal * 1.1;
    SolveP4Pf(problem.points2d, problem.points3d, around, &poses, &focals);
    ASSERT_FALSE(focals.empty()) << "trial " << trial;
    for (const double f : focals) {
      EXPECT_GE(f, around.min_focal);
      EXPECT_LE(f, around.max_focal);
    }
    EXPECT_LE(BestError(problem, poses, focals).second, 1e-6);
    // A range that excludes the truth returns exactly the unrestricted solutions inside it.
    P4PfOptions beside;
    beside.min_focal = problem.focal * 1.5;
    beside.max_focal = problem.focal * 100.0;
    SolveP4Pf(problem.points2d, problem.points3d, beside, &poses, &focals);
    size_t inside = 0;
    for (const double f : all_focals) inside += f >= beside.min_focal && f <= beside.max_focal;
    EXPECT_EQ(focals.size(), inside);
    for (const double f : focals) {
      EXPECT_GE(f, beside.min_focal);
      EXPECT_LE(f, beside.max_focal);
      EXPECT_GT(std::abs(f - problem.focal), 0.4 * problem.focal);
    }
    problems_with_others += inside > 0;
  }
  std::printf("P4Pf: %d / 50 problems have a solution with focal in [1.5, 100] x the truth\n",
              problems_with_others);
  P4PfOptions bad;
  bad.min_focal = -1.0;
  EXPECT_FALSE(bad.Validate().ok());
  EXPECT_NE(bad.Validate().message().find("min_focal"), std::string::npos);
  bad = P4PfOptions();
  bad.max_focal = 0.5;
  EXPECT_FALSE(bad.Validate().ok());
  EXPECT_TRUE(P4PfOptions().Validate().ok());
}

INSTANTIATE_TEST_SUITE_P(Methods, P4PfMethodTest,
                         ::testing::Values(P4PfMethod::kHiddenVariable, P4PfMethod::kMacaulay),
                         [](const ::testing::TestParamInfo<P4PfMethod>& info) {
                           return info.param == P4PfMethod::kHiddenVariable ? "HiddenVariable"
                                                                            : "Macaulay";
                         });

}  // namespace
}  // namespace cpfloc
