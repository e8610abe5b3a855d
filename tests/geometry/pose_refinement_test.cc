#include "geometry/pose_refinement.h"
#include "geometry/pose_refinement_internal.h"

#include <cmath>
#include <cstdio>
#include <random>

#include <gtest/gtest.h>

#include "geometry/synthetic.h"

namespace cpfloc {
namespace {

using testing::Project;
using testing::RandomPose;
using testing::RandomVisiblePoint;

TEST(PoseRefinementTest, ReducesErrorOnNoisyDataWithOutliers) {
  for (const bool refine_focal : {false, true}) {
    std::mt19937_64 rng(refine_focal ? 31 : 32);
    std::normal_distribution<double> noise(0.0, 1.0);
    std::uniform_real_distribution<double> image(-500.0, 500.0);
    const CameraPose truth = RandomPose(rng);
    const double focal = 1200.0;
    std::vector<Eigen::Vector2d> points2d;
    std::vector<Eigen::Vector3d> points3d;
    for (int i = 0; i < 200; ++i) {
      points3d.push_back(RandomVisiblePoint(truth, 0.5, rng));
      points2d.push_back(i % 10 == 0 ? Eigen::Vector2d(image(rng), image(rng))
                                     : Project(truth, focal, points3d.back()) +
                                           Eigen::Vector2d(noise(rng), noise(rng)));
    }
    CameraPose start = truth;
    start.rotation = Eigen::AngleAxisd(0.02, Eigen::Vector3d(1, 2, 3).normalized()) * truth.rotation;
    start.translation += Eigen::Vector3d(0.05, -0.04, 0.03);
    double estimated_focal = refine_focal ? focal * 1.05 : focal;
    const double start_error = testing::PoseError(start, truth);
    PoseRefinementOptions options;
    options.refine_focal = refine_focal;
    ASSERT_TRUE(options.Validate().ok());
    const PoseRefinementSummary summary =
        RefinePose(points2d, points3d, {}, options, &start, &estimated_focal);
    EXPECT_LT(summary.final_cost, summary.initial_cost);
    EXPECT_EQ(summary.num_used, 200u);
    const double final_error = testing::PoseError(start, truth);
    EXPECT_LT(final_error, start_error / 10.0) << "refine_focal " << refine_focal;
    EXPECT_LT(final_error, 5e-3);
    EXPECT_NEAR(start.rotation.determinant(), 1.0, 1e-12);
    if (refine_focal) EXPECT_NEAR(estimated_focal, focal, 0.01 * focal);
    else EXPECT_EQ(estimated_focal, focal);
  }
}

TEST(PoseRefinementTest, ExactDataStaysExactAndSubsetsAreRespected) {
  std::mt19937_64 rng(33);
  const CameraPose truth = RandomPose(rng);
  std::vector<Eigen::Vector2d> points2d;
  std::vector<Eigen::Vector3d> points3d;
  for (int i = 0; i < 20; ++i) {
    points3d.push_back(RandomVisiblePoint(truth, 0.5, rng));
    points2d.push_back(Project(truth, 800.0, points3d.back()));
  }
  points2d[0] += Eigen::Vector2d(300.0, 0.0);  // excluded below
  std::vector<size_t> subset;
  for (size_t i = 1; i < 20; ++i) subset.push_back(i);
  CameraPose pose = truth;
  double focal = 800.0;
  PoseRefinementOptions options;
  options.loss = RobustLoss::kTrivial;
  const PoseRefinementSummary summary = RefinePose(points2d, points3d, subset, options, &pose, &focal);
  EXPECT_EQ(summary.num_used, 19u);
  EXPECT_LT(testing::PoseError(pose, truth), 1e-9);
  PoseRefinementOptions bad;
  bad.loss_scale = 0.0;
  EXPECT_FALSE(bad.Validate().ok());
}

// A telephoto problem: `count` points at 50 +- relief / 2 m in a cone of half-angle tan 0.1 (11.4 deg
// field of view), focal 8000 px, Gaussian pixel noise. The focal trades against the distance
// there; only the depth relief tells them apart.
struct TelephotoProblem {
  CameraPose truth;
  double focal = 8000.0;
  std::vector<Eigen::Vector2d> points2d;
  std::vector<Eigen::Vector3d> points3d;
};

TelephotoProblem MakeTelephotoProblem(std::mt19937_64& rng, int count, double noise_px,
                                      double depth_relief_m = 10.0) {
  TelephotoProblem p;
  p.truth.rotation = testing::RandomRotation(rng);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  std::uniform_real_distribution<double> depth(50.0 - 0.5 * depth_relief_m, 50.0 + 0.5 * depth_relief_m);
  std::normal_distribution<double> noise(0.0, noise_px);
  p.truth.translation = Eigen::Vector3d(unit(rng), unit(rng), unit(rng));
  for (int i = 0; i < count; ++i) {
    const double z = depth(rng);
    const Eigen::Vector3d cam(0.1 * unit(rng) * z, 0.1 * unit(rng) * z, z);
    p.points3d.push_back(p.truth.rotation.transpose() * (cam - p.truth.translation));
    p.points2d.push_back(Project(p.truth, p.focal, p.points3d.back()) +
                         Eigen::Vector2d(noise(rng), noise(rng)));
  }
  return p;
}

// Start 10 % off in focal, the pose moved along the focal-depth valley (same image scale):
// where a P3P pose with the PFL focal of a narrow view lands.
void StartInTheValley(const TelephotoProblem& p, double focal_factor, CameraPose* pose, double* focal) {
  *pose = p.truth;
  *focal = p.focal * focal_factor;
  const Eigen::Vector3d centroid_cam = p.truth.Transform(p.points3d[0]);
  pose->translation.z() += (focal_factor - 1.0) * centroid_cam.z();
}

double AxialError(const CameraPose& estimate, const CameraPose& truth) {
  const Eigen::Vector3d axis = truth.rotation.transpose() * Eigen::Vector3d::UnitZ();
  return (estimate.center() - truth.center()).dot(axis);
}

TEST(PoseRefinementTest, NarrowFieldOfViewReachesTheMinimumFromAFocalTenPercentOff) {
  std::mt19937_64 rng(41);
  for (int trial = 0; trial < 20; ++trial) {
    const TelephotoProblem p = MakeTelephotoProblem(rng, 300, 0.5);
    // The minimum: refined from the truth to a tolerance far below the default's.
    PoseRefinementOptions tight;
    tight.refine_focal = true;
    tight.max_iterations = 200;
    tight.step_tolerance_sigmas = 1e-6;
    CameraPose minimum = p.truth;
    double minimum_focal = p.focal;
    const auto reference = RefinePose(p.points2d, p.points3d, {}, tight, &minimum, &minimum_focal);
    ASSERT_TRUE(reference.uncertainty.valid);
    PoseRefinementOptions options;
    options.refine_focal = true;
    CameraPose pose;
    double focal = 0.0;
    StartInTheValley(p, trial % 2 ? 1.1 : 0.9, &pose, &focal);
    const auto summary = RefinePose(p.points2d, p.points3d, {}, options, &pose, &focal);
    EXPECT_TRUE(summary.converged) << trial;
    EXPECT_LE(summary.iterations, options.max_iterations);
    // Within 5 % of the estimate's own standard deviation of the minimum (tolerance: 1 %).
    EXPECT_LT(std::abs(focal - minimum_focal), 0.05 * reference.uncertainty.focal_stddev) << trial;
    EXPECT_LT(std::abs(AxialError(pose, minimum)), 0.05 * reference.uncertainty.axial_stddev) << trial;
  }
}

// The predicted sigmas (covariance of the refinement) against the spread over noise draws.
TEST(PoseRefinementTest, PredictedFocalAndDepthSigmasMatchTheSpread) {
  std::mt19937_64 rng(42);
  constexpr int kTrials = 300;
  double focal_sq = 0.0, axial_sq = 0.0, predicted_focal = 0.0, predicted_axial = 0.0;
  double pixel_sigma = 0.0, correlation = 0.0;
  for (int trial = 0; trial < kTrials; ++trial) {
    const TelephotoProblem p = MakeTelephotoProblem(rng, 300, 1.0);
    PoseRefinementOptions options;
    options.refine_focal = true;
    options.loss = RobustLoss::kTrivial;  // Gaussian noise: the covariance is exact to first order
    CameraPose pose;
    double focal = 0.0;
    StartInTheValley(p, 1.05, &pose, &focal);
    const auto summary = RefinePose(p.points2d, p.points3d, {}, options, &pose, &focal);
    ASSERT_TRUE(summary.uncertainty.valid);
    focal_sq += std::pow((focal - p.focal) / p.focal, 2);
    axial_sq += std::pow(AxialError(pose, p.truth), 2);
    predicted_focal += summary.uncertainty.focal_stddev / focal;
    predicted_axial += summary.uncertainty.axial_stddev;
    pixel_sigma += summary.uncertainty.pixel_sigma;
    correlation += summary.uncertainty.focal_axial_correlation;
  }
  const double focal_ratio = std::sqrt(focal_sq / kTrials) / (predicted_focal / kTrials);
  const double axial_ratio = std::sqrt(axial_sq / kTrials) / (predicted_axial / kTrials);
  std::printf("telephoto, 300 points, 1 px: focal sigma predicted %.3f %% (spread / predicted %.2f), "
              "depth sigma predicted %.3f m (%.2f), pixel sigma %.3f, focal-depth correlation %.3f\n",
              100 * predicted_focal / kTrials, focal_ratio, predicted_axial / kTrials, axial_ratio,
              pixel_sigma / kTrials, correlation / kTrials);
  EXPECT_NEAR(focal_ratio, 1.0, 0.15);
  EXPECT_NEAR(axial_ratio, 1.0, 0.15);
  EXPECT_NEAR(pixel_sigma / kTrials, 1.0, 0.05);
  EXPECT_GT(std::abs(correlation / kTrials), 0.9);  // the focal-depth valley
}

TEST(PoseRefinementTest, FocalPriorNarrowsTheFocalAndDepthAndPullsTowardsItsValue) {
  std::mt19937_64 rng(43);
  // A nearly flat scene (0.5 m of relief at 50 m): the data alone hardly fix the focal.
  const TelephotoProblem p = MakeTelephotoProblem(rng, 300, 1.0, 0.5);
  PoseRefinementOptions free;
  free.refine_focal = true;
  CameraPose free_pose;
  double free_focal = 0.0;
  StartInTheValley(p, 1.1, &free_pose, &free_focal);
  const auto free_summary = RefinePose(p.points2d, p.points3d, {}, free, &free_pose, &free_focal);
  ASSERT_TRUE(free_summary.uncertainty.valid);
  ASSERT_GT(free_summary.uncertainty.focal_stddev / p.focal, 0.02);  // a weak focal without prior

  PoseRefinementOptions prior = free;
  prior.focal_prior = p.focal;
  prior.focal_prior_relative_sigma = 0.005;
  ASSERT_TRUE(prior.Validate().ok());
  CameraPose pose;
  double focal = 0.0;
  StartInTheValley(p, 1.1, &pose, &focal);
  const auto summary = RefinePose(p.points2d, p.points3d, {}, prior, &pose, &focal);
  ASSERT_TRUE(summary.uncertainty.valid);
  // Combined information: about the prior's sigma when the data's is much wider.
  EXPECT_LT(summary.uncertainty.focal_stddev / p.focal, 0.0055);
  EXPECT_LT(summary.uncertainty.axial_stddev, 0.5 * free_summary.uncertainty.axial_stddev);
  EXPECT_LT(std::abs(focal - p.focal) / p.focal, 0.015);
  EXPECT_LT(std::abs(AxialError(pose, p.truth)), 3.0 * summary.uncertainty.axial_stddev);

  // A wrong but confident prior wins over weak data.
  PoseRefinementOptions wrong = free;
  wrong.focal_prior = 1.2 * p.focal;
  wrong.focal_prior_relative_sigma = 1e-4;
  StartInTheValley(p, 1.1, &pose, &focal);
  RefinePose(p.points2d, p.points3d, {}, wrong, &pose, &focal);
  EXPECT_NEAR(focal / p.focal, 1.2, 0.002);

  PoseRefinementOptions half = free;
  half.focal_prior = p.focal;  // no sigma
  EXPECT_FALSE(half.Validate().ok());
  half.focal_prior_relative_sigma = -0.1;
  EXPECT_FALSE(half.Validate().ok());
  PoseRefinementOptions tolerance;
  tolerance.step_tolerance_sigmas = 0.0;
  EXPECT_FALSE(tolerance.Validate().ok());
}

// The hand-folded normal equations equal sum w J^T J and sum w J^T r with J taken by central
// differences of the projection under RefinePose's update (rotation about the pivot, translation,
// log f); the robust cost equals the per-point sum of the loss, huge residuals included.
TEST(PoseRefinementTest, NormalEquationsAndCostMatchTheirDefinitions) {
  std::mt19937_64 rng(41);
  const CameraPose pose = RandomPose(rng);
  const double focal = 1300.0;
  std::normal_distribution<double> noise(0.0, 3.0);
  std::vector<Eigen::Vector2d> points2d;
  std::vector<Eigen::Vector3d> points3d;
  for (int i = 0; i < 300; ++i) {
    points3d.push_back(RandomVisiblePoint(pose, 0.5, rng));
    points2d.push_back(Project(pose, focal, points3d.back()) + Eigen::Vector2d(noise(rng), noise(rng)));
  }
  points2d[7] += Eigen::Vector2d(1e60, 0.0);  // a factor 1 + s / c2 beyond 1e100: its own log1p
  points3d.push_back(pose.rotation.transpose() * (Eigen::Vector3d(0.1, 0.2, -3.0) - pose.translation));
  points2d.push_back(Eigen::Vector2d::Zero());  // behind the camera: not used
  const Eigen::Vector3d pivot(0.3, -0.2, 4.0);

  for (const RobustLoss loss : {RobustLoss::kCauchy, RobustLoss::kHuber, RobustLoss::kTrivial}) {
    const double loss_scale = 2.0, c2 = loss_scale * loss_scale;
    std::vector<refinement_internal::UsedResidual> residuals;
    const double cost = refinement_internal::TransformAndCost(points2d, points3d, {}, pose, focal,
                                                              loss, loss_scale, &residuals);
    ASSERT_EQ(residuals.size(), 300u);
    double expected_cost = 0.0;
    for (size_t i = 0; i < 300; ++i) {
      const double s = (Project(pose, focal, points3d[i]) - points2d[i]).squaredNorm();
      expected_cost += loss == RobustLoss::kCauchy  ? c2 * std::log1p(s / c2)
                       : loss == RobustLoss::kHuber ? (s <= c2 ? s : 2.0 * std::sqrt(c2 * s) - c2)
                                                    : s;
    }
    EXPECT_NEAR(cost, expected_cost, 1e-12 * expected_cost);
    if (loss == RobustLoss::kTrivial) continue;  // the 1e60 residual makes w J^T J meaningless

    for (const bool refine_focal : {false, true}) {
      Eigen::Matrix<double, 7, 7> hessian, expected_hessian = Eigen::Matrix<double, 7, 7>::Zero();
      Eigen::Matrix<double, 7, 1> gradient, expected_gradient = Eigen::Matrix<double, 7, 1>::Zero();
      const auto sums = refinement_internal::AccumulateNormalEquations(
          residuals, pivot, focal, loss, loss_scale, refine_focal, &hessian, &gradient);
      double expected_weights = 0.0;
      for (size_t i = 0; i < 300; ++i) {
        const Eigen::Vector3d cam = pose.Transform(points3d[i]);
        const Eigen::Vector2d r = focal * cam.head<2>() / cam.z() - points2d[i];
        const double s = r.squaredNorm();
        const double w = loss == RobustLoss::kCauchy ? 1.0 / (1.0 + s / c2)
                                                     : (s <= c2 ? 1.0 : std::sqrt(c2 / s));
        const auto project = [&](const Eigen::Matrix<double, 7, 1>& d) {
          const double angle = d.head<3>().norm();
          const Eigen::Matrix3d turn =
              angle > 0 ? Eigen::AngleAxisd(angle, d.head<3>() / angle).toRotationMatrix()
                        : Eigen::Matrix3d::Identity();
          const Eigen::Vector3d moved = turn * (cam - pivot) + pivot + d.segment<3>(3);
          return Eigen::Vector2d(focal * std::exp(d[6]) * moved.head<2>() / moved.z());
        };
        Eigen::Matrix<double, 2, 7> jacobian = Eigen::Matrix<double, 2, 7>::Zero();
        for (int k = 0; k < (refine_focal ? 7 : 6); ++k) {
          Eigen::Matrix<double, 7, 1> d = Eigen::Matrix<double, 7, 1>::Zero();
          d[k] = 1e-6;
          jacobian.col(k) = (project(d) - project(-d)) / 2e-6;
        }
        expected_hessian += w * jacobian.transpose() * jacobian;
        expected_gradient += w * jacobian.transpose() * r;
        expected_weights += w;
      }
      EXPECT_NEAR(sums.weights, expected_weights, 1e-12 * expected_weights);
      const double scale = expected_hessian.cwiseAbs().maxCoeff();
      EXPECT_LT((hessian - expected_hessian).cwiseAbs().maxCoeff(), 1e-6 * scale)
          << "loss " << static_cast<int>(loss) << " refine_focal " << refine_focal;
      EXPECT_LT((gradient - expected_gradient).cwiseAbs().maxCoeff(),
                1e-6 * expected_gradient.cwiseAbs().maxCoeff());
      if (!refine_focal) {
        EXPECT_EQ(hessian.col(6).cwiseAbs().sum(), 0.0);
        EXPECT_EQ(gradient(6), 0.0);
      }
    }
  }
}

}  // namespace
}  // namespace cpfloc
