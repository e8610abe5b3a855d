#include "geometry/ransac/ransac.h"

#include <algorithm>
#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "geometry/absolute_pose_estimators.h"
#include "geometry/synthetic.h"

namespace cpfloc {
namespace {

using testing::Project;
using testing::RandomPose;
using testing::RandomVisiblePoint;

struct Correspondences {
  CameraPose truth;
  double focal = 0.0;
  std::vector<Eigen::Vector2d> points2d;  // centred pixels
  std::vector<Eigen::Vector3d> points3d;
  std::vector<char> is_inlier;
};

// `num` correspondences, a fraction `outlier_ratio` of them with random image positions.
Correspondences MakeCorrespondences(uint64_t seed, size_t num, double outlier_ratio,
                                    double noise_pixels) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> noise(0.0, noise_pixels);
  std::uniform_real_distribution<double> image(-600.0, 600.0);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  Correspondences c;
  c.truth = RandomPose(rng);
  c.focal = 1000.0;
  for (size_t i = 0; i < num; ++i) {
    const Eigen::Vector3d X = RandomVisiblePoint(c.truth, 0.6, rng);
    const bool outlier = unit(rng) < outlier_ratio;
    c.points3d.push_back(X);
    c.points2d.push_back(outlier ? Eigen::Vector2d(image(rng), image(rng))
                                 : Project(c.truth, c.focal, X) +
                                       Eigen::Vector2d(noise(rng), noise(rng)));
    c.is_inlier.push_back(!outlier);
  }
  return c;
}

size_t CountTrueInliersFound(const Correspondences& c, const std::vector<size_t>& inliers) {
  size_t n = 0;
  for (const size_t i : inliers) n += c.is_inlier[i];
  return n;
}

TEST(RansacTest, KnownFocalFindsPoseWith80PercentOutliers) {
  for (const bool lo : {false, true}) {
    const Correspondences c = MakeCorrespondences(21, 500, 0.8, 0.5);
    RansacOptions options;
    options.max_iterations = 10000;
    options.enable_local_optimization = lo;
    const StatusOr<AbsolutePoseResult> result =
        EstimateAbsolutePose(c.points2d, c.points3d, c.focal, options, 3.0);
    ASSERT_TRUE(result.ok()) << result.status().ToString();
    ASSERT_TRUE(result->success);
    EXPECT_LT(testing::PoseError(result->cam_from_world, c.truth), 0.02) << "lo " << lo;
    const size_t true_inliers = std::count(c.is_inlier.begin(), c.is_inlier.end(), 1);
    EXPECT_GE(CountTrueInliersFound(c, result->inlier_indices), true_inliers * 95 / 100);
    EXPECT_EQ(result->inlier_indices.size(), result->num_inliers);
    if (lo) EXPECT_GT(result->stats.num_lo_runs, 0u);
    else EXPECT_EQ(result->stats.num_lo_runs, 0u);
  }
}

TEST(RansacTest, UnknownFocalFindsPoseAndFocalWith80PercentOutliers) {
  for (const bool lo : {false, true}) {
    const Correspondences c = MakeCorrespondences(22, 500, 0.8, 0.5);
    RansacOptions options;
    options.max_iterations = 20000;
    options.enable_local_optimization = lo;
    options.num_hypotheses_to_keep = 10;
    P4PfOptions p4pf;
    p4pf.min_focal = 100.0;
    p4pf.max_focal = 10000.0;
    const StatusOr<AbsolutePoseResult> result =
        EstimateAbsolutePoseUnknownFocal(c.points2d, c.points3d, p4pf, options, 3.0);
    ASSERT_TRUE(result.ok()) << result.status().ToString();
    ASSERT_TRUE(result->success);
    EXPECT_LT(testing::PoseError(result->cam_from_world, c.truth), 0.03) << "lo " << lo;
    EXPECT_NEAR(result->focal, c.focal, 0.03 * c.focal) << "lo " << lo;
    const size_t true_inliers = std::count(c.is_inlier.begin(), c.is_inlier.end(), 1);
    EXPECT_GE(CountTrueInliersFound(c, result->inlier_indices), true_inliers * 9 / 10);
    // Top-N hypotheses: at most N, sorted by inlier count, the first one as good as the best.
    ASSERT_FALSE(result->hypotheses.empty());
    EXPECT_LE(result->hypotheses.size(), 10u);
    for (size_t h = 1; h < result->hypotheses.size(); ++h) {
      EXPECT_GE(result->hypotheses[h - 1].num_inliers, result->hypotheses[h].num_inliers);
    }
    EXPECT_GE(result->hypotheses.front().num_inliers, result->num_inliers);
    for (const PoseHypothesis& h : result->hypotheses) EXPECT_GT(h.focal, 0.0);
  }
}

TEST(RansacTest, GeometricFocalGridCoversTheRangeWithinItsStep) {
  const std::vector<double> grid = GeometricFocalGrid(300.0, 10000.0, 1.2);
  ASSERT_EQ(grid.size(), 21u);  // ceil(log(10000 / 300) / log(1.2)) = 20 steps
  EXPECT_DOUBLE_EQ(grid.front(), 300.0);
  EXPECT_NEAR(grid.back(), 10000.0, 1e-9);
  for (size_t i = 1; i < grid.size(); ++i) {
    EXPECT_GT(grid[i] / grid[i - 1], 1.0);
    EXPECT_LE(grid[i] / grid[i - 1], 1.2 + 1e-12);
  }
  EXPECT_EQ(GeometricFocalGrid(500.0, 500.0, 1.2), std::vector<double>{500.0});
  EXPECT_TRUE(GeometricFocalGrid(500.0, 1000.0, 1.0).empty());
  EXPECT_TRUE(GeometricFocalGrid(0.0, 1000.0, 1.2).empty());
  EXPECT_TRUE(GeometricFocalGrid(1000.0, 500.0, 1.2).empty());
}

// P3P over a focal grid: 85 % outliers, 2,000 samples (P4Pf would draw an all-inlier sample
// with probability 0.15^4 = 5e-4 per sample, the grid's triples 0.15^3 = 3.4e-3). LO then
// refines the focal off the grid.
TEST(RansacTest, FocalGridFindsPoseAndFocalWith85PercentOutliers) {
  const std::vector<double> grid = GeometricFocalGrid(300.0, 10000.0, 1.2);
  for (uint64_t seed = 30; seed < 35; ++seed) {
    const Correspondences c = MakeCorrespondences(seed, 200, 0.85, 0.5);
    RansacOptions options;
    options.max_iterations = 2000;
    options.enable_local_optimization = true;
    const StatusOr<AbsolutePoseResult> result =
        EstimateAbsolutePoseFocalGrid(c.points2d, c.points3d, grid, options, 10.0);
    ASSERT_TRUE(result.ok()) << result.status().ToString();
    ASSERT_TRUE(result->success) << "seed " << seed;
    EXPECT_LT(testing::PoseError(result->cam_from_world, c.truth), 0.03) << "seed " << seed;
    EXPECT_NEAR(result->focal, c.focal, 0.03 * c.focal) << "seed " << seed;
    const size_t true_inliers = std::count(c.is_inlier.begin(), c.is_inlier.end(), 1);
    EXPECT_GE(CountTrueInliersFound(c, result->inlier_indices), true_inliers * 9 / 10) << "seed " << seed;
    EXPECT_GT(result->stats.num_lo_runs, 0u);
  }
  // Without LO the focal is the nearest grid node's (within a factor sqrt(1.2)) and the pose is
  // still the right one's neighbourhood.
  const Correspondences c = MakeCorrespondences(30, 200, 0.85, 0.5);
  RansacOptions options;
  options.max_iterations = 2000;
  const auto plain = EstimateAbsolutePoseFocalGrid(c.points2d, c.points3d, grid, options, 10.0);
  ASSERT_TRUE(plain.ok() && plain->success);
  EXPECT_NE(std::find(grid.begin(), grid.end(), plain->focal), grid.end());
  EXPECT_LT(std::abs(std::log(plain->focal / c.focal)), std::log(1.2));
  EXPECT_LT(testing::PoseError(plain->cam_from_world, c.truth), 0.2);
}

TEST(RansacTest, FocalGridRejectsABadGrid) {
  const Correspondences c = MakeCorrespondences(36, 20, 0.0, 0.0);
  const auto empty = EstimateAbsolutePoseFocalGrid(c.points2d, c.points3d, {}, RansacOptions(), 3.0);
  EXPECT_FALSE(empty.ok());
  EXPECT_NE(empty.status().message().find("focal grid is empty"), std::string::npos);
  const std::vector<double> descending = {2000.0, 1000.0};
  const auto bad = EstimateAbsolutePoseFocalGrid(c.points2d, c.points3d, descending, RansacOptions(), 3.0);
  EXPECT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("focal grid[1] = 1000"), std::string::npos);
  const std::vector<double> grid = {1000.0};
  const auto few = EstimateAbsolutePoseFocalGrid(std::span(c.points2d).first(2),
                                                 std::span(c.points3d).first(2), grid,
                                                 RansacOptions(), 3.0);
  ASSERT_TRUE(few.ok());
  EXPECT_FALSE(few->success);  // fewer correspondences than a sample
}

TEST(RansacTest, DeterministicForASeedAndAdaptiveStopping) {
  const Correspondences c = MakeCorrespondences(23, 200, 0.3, 0.5);
  RansacOptions options;
  options.seed = 77;
  const auto a = EstimateAbsolutePose(c.points2d, c.points3d, c.focal, options, 3.0);
  const auto b = EstimateAbsolutePose(c.points2d, c.points3d, c.focal, options, 3.0);
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ(a->stats.iterations, b->stats.iterations);
  EXPECT_EQ(a->inlier_indices, b->inlier_indices);
  EXPECT_EQ(a->cam_from_world.rotation, b->cam_from_world.rotation);
  // 70% inliers, 3-point samples: confidence 0.9999 needs ~ 23 samples, far below the cap.
  EXPECT_LT(a->stats.iterations, 200u);
  options.min_iterations = 500;
  const auto c500 = EstimateAbsolutePose(c.points2d, c.points3d, c.focal, options, 3.0);
  EXPECT_EQ(c500->stats.iterations, 500u);
}

TEST(RansacTest, HandlesTooFewPointsAndBadArguments) {
  const Correspondences c = MakeCorrespondences(24, 3, 0.0, 0.0);
  const auto few = EstimateAbsolutePoseUnknownFocal(c.points2d, c.points3d, P4PfOptions(), RansacOptions(), 3.0);
  ASSERT_TRUE(few.ok());
  EXPECT_FALSE(few->success);

  std::vector<Eigen::Vector3d> shorter(c.points3d.begin(), c.points3d.end() - 1);
  EXPECT_FALSE(EstimateAbsolutePose(c.points2d, shorter, 1000.0, RansacOptions(), 3.0).ok());
  EXPECT_FALSE(EstimateAbsolutePose(c.points2d, c.points3d, -1.0, RansacOptions(), 3.0).ok());
  EXPECT_FALSE(EstimateAbsolutePose(c.points2d, c.points3d, 1000.0, RansacOptions(), 0.0).ok());
  RansacOptions bad;
  bad.confidence = 1.5;
  const auto status = EstimateAbsolutePose(c.points2d, c.points3d, 1000.0, bad, 3.0);
  ASSERT_FALSE(status.ok());
  EXPECT_NE(status.status().message().find("confidence"), std::string::npos);
}

// A toy estimator (1D line through the origin) checks the generic template on its own.
struct SlopeEstimator {
  using Model = double;
  static constexpr int kSampleSize = 1;
  std::vector<Eigen::Vector2d> points;
  size_t num_data() const { return points.size(); }
  int GenerateModels(const size_t* sample, std::vector<Model>* models) const {
    models->clear();
    if (points[sample[0]].x() == 0.0) return 0;
    models->push_back(points[sample[0]].y() / points[sample[0]].x());
    return 1;
  }
  double ScoreModel(const Model& slope, size_t* num_inliers) const {
    double score = 0.0;
    *num_inliers = 0;
    for (const auto& p : points) {
      const double e = std::pow(p.y() - slope * p.x(), 2);
      if (e < 0.01) ++*num_inliers;
      score += std::min(e, 0.01);
    }
    return score;
  }
  void InlierMask(const Model& slope, std::vector<char>* mask) const {
    mask->clear();
    for (const auto& p : points) mask->push_back(std::pow(p.y() - slope * p.x(), 2) < 0.01);
  }
  void Refine(Model*) const {}
};

TEST(RansacTest, KeepsDistinctTopHypotheses) {
  SlopeEstimator estimator;
  for (int i = 1; i <= 30; ++i) estimator.points.emplace_back(i, 2.0 * i);   // slope 2
  for (int i = 1; i <= 20; ++i) estimator.points.emplace_back(i, -1.0 * i);  // slope -1
  for (int i = 1; i <= 10; ++i) estimator.points.emplace_back(i, 5.0 * i);   // slope 5
  RansacOptions options;
  options.min_iterations = 300;
  options.num_hypotheses_to_keep = 3;
  const RansacResult<double> result = Ransac(estimator, options);
  ASSERT_TRUE(result.success);
  EXPECT_DOUBLE_EQ(result.model, 2.0);
  ASSERT_EQ(result.hypotheses.size(), 3u);
  EXPECT_DOUBLE_EQ(result.hypotheses[0].model, 2.0);
  EXPECT_EQ(result.hypotheses[0].num_inliers, 30u);
  EXPECT_DOUBLE_EQ(result.hypotheses[1].model, -1.0);
  EXPECT_EQ(result.hypotheses[1].num_inliers, 20u);
  EXPECT_DOUBLE_EQ(result.hypotheses[2].model, 5.0);
  EXPECT_EQ(result.stats.inlier_indices.size(), 30u);
}


TEST(RansacTest, WithoutDeduplicationEveryFindOfAHypothesisIsKept) {
  // The slope-2 points are found again and again; without de-duplication the kept list fills
  // with copies of that hypothesis, with it each slope is kept once.
  SlopeEstimator estimator;
  for (int i = 1; i <= 30; ++i) estimator.points.emplace_back(i, 2.0 * i);
  for (int i = 1; i <= 20; ++i) estimator.points.emplace_back(i, -1.0 * i);
  RansacOptions options;
  options.min_iterations = 200;
  options.num_hypotheses_to_keep = 5;
  options.deduplicate_hypotheses = false;
  const RansacResult<double> copies = Ransac(estimator, options);
  ASSERT_EQ(copies.hypotheses.size(), 5u);
  for (const auto& h : copies.hypotheses) EXPECT_DOUBLE_EQ(h.model, 2.0);
  options.deduplicate_hypotheses = true;
  const RansacResult<double> distinct = Ransac(estimator, options);
  ASSERT_EQ(distinct.hypotheses.size(), 2u);
  EXPECT_DOUBLE_EQ(distinct.hypotheses[1].model, -1.0);
}

// A minimal solver with two solutions per sample, like P4Pf's several roots: the sample's slope
// and a second root, slope -1, whatever the sample.
struct TwoRootSlopeEstimator : SlopeEstimator {
  int GenerateModels(const size_t* sample, std::vector<Model>* models) const {
    SlopeEstimator::GenerateModels(sample, models);
    models->push_back(-1.0);
    return static_cast<int>(models->size());
  }
};

TEST(RansacTest, OneHypothesisPerSampleKeepsOnlyEachSamplesBestRoot) {
  // 30 points on slope 2, 20 on slope -1. Every sample's second root (-1, 20 inliers) is a
  // hypothesis of its own unless only each sample's best root is kept (the authors' PFL loop):
  // then a slope-2 sample keeps slope 2 alone and the -1 hypotheses are the slope -1 samples'.
  TwoRootSlopeEstimator estimator;
  for (int i = 1; i <= 30; ++i) estimator.points.emplace_back(i, 2.0 * i);
  for (int i = 1; i <= 20; ++i) estimator.points.emplace_back(i, -1.0 * i);
  RansacOptions options;
  options.min_iterations = options.max_iterations = 100;
  options.scoring = RansacScoring::kInlierCount;
  options.num_hypotheses_to_keep = 1000;
  options.deduplicate_hypotheses = false;
  const auto count = [](const RansacResult<double>& r, double slope) {
    return std::count_if(r.hypotheses.begin(), r.hypotheses.end(),
                         [&](const auto& h) { return h.model == slope; });
  };
  const RansacResult<double> every_root = Ransac(estimator, options);
  ASSERT_EQ(every_root.hypotheses.size(), 200u);
  // Every sample's second root, plus the first root of the slope -1 samples.
  EXPECT_EQ(count(every_root, -1.0), 100 + (100 - count(every_root, 2.0)));
  options.keep_best_hypothesis_per_sample = true;
  const RansacResult<double> best_root = Ransac(estimator, options);
  ASSERT_EQ(best_root.hypotheses.size(), 100u);  // one per sample
  // Same seed, same samples: the slope-2 samples keep slope 2 only, the others slope -1 once.
  EXPECT_EQ(count(best_root, 2.0), count(every_root, 2.0));
  EXPECT_EQ(count(best_root, -1.0), 100 - count(every_root, 2.0));
  EXPECT_GT(count(best_root, 2.0), 0);
  EXPECT_DOUBLE_EQ(best_root.model, every_root.model);  // the best model is the same
  EXPECT_EQ(best_root.hypotheses.front().num_inliers, 30u);
}

// Inlier-count scoring takes the most inliers even when MSAC prefers a tighter fit with fewer.
TEST(RansacTest, InlierCountScoringPrefersMoreInliersOverALowerMsacScore) {
  // Slope 1: (100, 100) and 12 points 0.09 off the line (squared error 0.0081 < 0.01): 13
  // inliers, MSAC score 12 * 0.0081 + 10 * 0.01 = 0.197. Slope 3: 10 exact points, 10 inliers,
  // score 13 * 0.01 = 0.13. MSAC takes slope 3, the inlier count slope 1.
  SlopeEstimator estimator;
  estimator.points.emplace_back(100, 100);
  for (int i = 1; i <= 12; ++i) estimator.points.emplace_back(i, i + (i % 2 == 0 ? 0.09 : -0.09));
  for (int i = 1; i <= 10; ++i) estimator.points.emplace_back(i, 3.0 * i);
  RansacOptions options;
  options.min_iterations = 200;
  const RansacResult<double> msac = Ransac(estimator, options);
  options.scoring = RansacScoring::kInlierCount;
  const RansacResult<double> count = Ransac(estimator, options);
  ASSERT_TRUE(msac.success && count.success);
  EXPECT_DOUBLE_EQ(msac.model, 3.0);
  EXPECT_EQ(msac.stats.num_inliers, 10u);
  EXPECT_DOUBLE_EQ(count.model, 1.0);
  EXPECT_EQ(count.stats.num_inliers, 13u);
}

// With sample groups a minimal sample never holds two data of one group; fewer groups than a
// sample means no sample at all.
struct PairEstimator {
  using Model = double;
  static constexpr int kSampleSize = 2;
  std::vector<uint32_t> groups;
  mutable size_t samples = 0, samples_within_a_group = 0;
  size_t num_data() const { return groups.size(); }
  uint32_t SampleGroup(size_t i) const { return groups[i]; }
  int GenerateModels(const size_t* sample, std::vector<Model>* models) const {
    ++samples;
    if (groups[sample[0]] == groups[sample[1]]) ++samples_within_a_group;
    models->assign(1, 0.0);
    return 1;
  }
  double ScoreModel(const Model&, size_t* num_inliers) const {
    *num_inliers = 1;
    return 1.0;
  }
  void InlierMask(const Model&, std::vector<char>* mask) const { mask->assign(groups.size(), 1); }
  void Refine(Model*) const {}
};

TEST(RansacTest, SampleGroupsNeverShareASample) {
  PairEstimator estimator;
  // 40 data in group 7, one each in groups 1 and 2: most random pairs would be two of group 7.
  estimator.groups.assign(40, 7);
  estimator.groups.push_back(1);
  estimator.groups.push_back(2);
  RansacOptions options;
  options.min_iterations = options.max_iterations = 300;
  ASSERT_TRUE(Ransac(estimator, options).success);
  EXPECT_EQ(estimator.samples, 300u);
  EXPECT_EQ(estimator.samples_within_a_group, 0u);
  // One group only: no valid sample exists, none is drawn.
  PairEstimator one_group;
  one_group.groups.assign(10, 3);
  EXPECT_FALSE(Ransac(one_group, options).success);
  EXPECT_EQ(one_group.samples, 0u);
}

TEST(RansacTest, PoseEstimatorsTakeSampleGroupsOfTheRightSize) {
  const Correspondences c = MakeCorrespondences(24, 40, 0.0, 0.5);
  std::vector<uint32_t> groups(c.points2d.size());
  for (size_t i = 0; i < groups.size(); ++i) groups[i] = static_cast<uint32_t>(i / 2);
  EXPECT_TRUE(EstimateAbsolutePose(c.points2d, c.points3d, 1000.0, RansacOptions(), 3.0, groups)->success);
  groups.pop_back();
  const auto wrong = EstimateAbsolutePose(c.points2d, c.points3d, 1000.0, RansacOptions(), 3.0, groups);
  ASSERT_FALSE(wrong.ok());
  EXPECT_NE(wrong.status().message().find("sample_groups"), std::string::npos);
}

}  // namespace
}  // namespace cpfloc
