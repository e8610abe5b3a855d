// P3P and P4Pf under the conditions that break minimal solvers (stress_problems.h): near-planar
// scenes (relief 1e-2 ... 1e-5), narrow fields of view (6-17 deg, points 50-500 m away) and
// pixel noise (0.5-2 px). For each condition and solver: the share of problems whose best
// solution is within the tolerance, and the median / 90th percentile of the best solution's
// error, each against a bound measured on this solver (2,000 problems per condition, fixed
// seeds) with a margin. The error of a solution is the worst of its rotation error (radians),
// camera-centre error / scene depth and (P4Pf) focal error / focal.
#include <gtest/gtest.h>

#include <cstdio>
#include <random>

#include "geometry/solvers/p3p.h"
#include "geometry/solvers/p4pf.h"
#include "geometry/stress_problems.h"

namespace cpfloc {
namespace {

using testing::ErrorsOf;
using testing::MakeStressProblem;
using testing::PoseErrors;
using testing::Quantile;
using testing::StressCondition;
using testing::StressConditions;
using testing::StressProblem;

constexpr int kProblems = 2000;

struct Measured {
  double success_rate = 0.0;  // best error <= tolerance
  double median = INFINITY, p90 = INFINITY;
  double no_solution_rate = 0.0;
};

// Exact data must be solved to 1e-6; with noise a solution within 1 % (0.57 deg, 1 % of the
// depth, 1 % of the focal) is what RANSAC can use.
double Tolerance(const StressCondition& c) { return c.noise_px > 0.0 ? 1e-2 : 1e-6; }

template <typename Solve>
Measured Measure(const StressCondition& condition, int num_points, uint64_t seed, Solve solve) {
  std::mt19937_64 rng(seed);
  std::vector<double> best_errors;
  int successes = 0, empty = 0;
  for (int trial = 0; trial < kProblems; ++trial) {
    const StressProblem problem = MakeStressProblem(condition, num_points, rng);
    const double best = solve(problem);
    if (!std::isfinite(best)) ++empty;
    best_errors.push_back(best);
    successes += best <= Tolerance(condition) ? 1 : 0;
  }
  Measured m;
  m.success_rate = static_cast<double>(successes) / kProblems;
  m.no_solution_rate = static_cast<double>(empty) / kProblems;
  m.median = Quantile(best_errors, 0.5);
  m.p90 = Quantile(best_errors, 0.9);
  return m;
}

double BestP3PError(const StressProblem& p) {
  Eigen::Vector3d bearings[3], points[3];
  for (int i = 0; i < 3; ++i) {
    bearings[i] = Eigen::Vector3d(p.points2d[i].x() / p.focal, p.points2d[i].y() / p.focal, 1.0).normalized();
    points[i] = p.points3d[i];
  }
  std::vector<CameraPose> poses;
  SolveP3P(bearings, points, &poses);
  double best = INFINITY;
  for (const CameraPose& pose : poses) best = std::min(best, ErrorsOf(p, pose, p.focal).Worst(false));
  return best;
}

double BestP4PfError(const StressProblem& p, const P4PfOptions& options) {
  std::vector<CameraPose> poses;
  std::vector<double> focals;
  SolveP4Pf(p.points2d.data(), p.points3d.data(), options, &poses, &focals);
  double best = INFINITY;
  for (size_t s = 0; s < poses.size(); ++s) best = std::min(best, ErrorsOf(p, poses[s], focals[s]).Worst(true));
  return best;
}

// The localizer's focal range for a 1000 px image: [0.3, 10] x 1000 px.
P4PfOptions LocalizerFocalRange() {
  P4PfOptions options;
  options.min_focal = 300.0;
  options.max_focal = 10000.0;
  return options;
}

struct Bound {
  const char* condition;
  double min_success_rate, max_median, max_p90;
  double max_no_solution_rate = 0.0;
};

void ExpectWithin(const char* solver, const StressCondition& c, const Measured& m,
                  const std::vector<Bound>& bounds) {
  std::printf("[ stress   ] %-14s %-24s success %6.2f %%  (none %5.2f %%)  median %.2e  p90 %.2e\n",
              solver, c.name.c_str(), 100.0 * m.success_rate, 100.0 * m.no_solution_rate,
              m.median, m.p90);
  for (const Bound& b : bounds) {
    if (c.name != b.condition) continue;
    EXPECT_GE(m.success_rate, b.min_success_rate) << solver << ", " << c.name;
    EXPECT_LE(m.median, b.max_median) << solver << ", " << c.name;
    EXPECT_LE(m.p90, b.max_p90) << solver << ", " << c.name;
    EXPECT_LE(m.no_solution_rate, b.max_no_solution_rate) << solver << ", " << c.name;
    return;
  }
  ADD_FAILURE() << "no bound for " << solver << ", " << c.name;
}

// Bounds: success rate measured minus 2 points (the runs are deterministic; the margin is for
// other compilers and CPUs), error quantiles: exact data 100 x the measured round-off, noisy
// data 1.25 x the measured value.
TEST(SolverStressTest, P3P) {
  // measured: success 100 % everywhere exact, 83.30 / 64.60 / 34.80 % with noise; exact median
  // <= 6.0e-14, p90 <= 6.1e-13; noise median 3.38e-3 / 6.87e-3 / 1.44e-2, p90 1.68e-2 / 3.47e-2
  // / 8.00e-2; no solution 0.20 / 0.35 / 0.85 % with noise.
  const std::vector<Bound> bounds = {
      {"relief 0.01000", 0.98, 1e-12, 1e-10},
      {"relief 0.00100", 0.98, 1e-12, 1e-10},
      {"relief 0.00010", 0.98, 1e-12, 1e-10},
      {"relief 0.00001", 0.98, 1e-12, 1e-10},
      {"fov 6 deg, 50-500 m", 0.98, 1e-11, 1e-10},
      {"fov 10 deg, 50-500 m", 0.98, 1e-12, 1e-10},
      {"fov 17 deg, 50-500 m", 0.98, 1e-12, 1e-10},
      {"noise 0.5 px", 0.813, 4.2e-3, 2.1e-2, 0.01},
      {"noise 1.0 px", 0.626, 8.6e-3, 4.3e-2, 0.01},
      {"noise 2.0 px", 0.328, 1.8e-2, 1.0e-1, 0.02},
  };
  uint64_t seed = 100;
  for (const StressCondition& c : StressConditions()) {
    ExpectWithin("P3P", c, Measure(c, 3, seed++, BestP3PError), bounds);
  }
}

// Both quadric methods on the same problems: the hidden-variable solver (default, 3x faster,
// bench/geometry/solvers_bench.cc) keeps the Macaulay solver's success rate on every condition.
TEST(SolverStressTest, P4PfBothMethods) {
  // measured (hidden variable; Macaulay the same to 0.05 points): success 100 / 99.85 / 97.70 /
  // 86.65 % for relief 1e-2 ... 1e-5, 99.95 / 100 / 100 % for 6 / 10 / 17 deg, 43.75 / 23.85 /
  // 8.50 % with 0.5 / 1 / 2 px noise (no solution 6.65 / 11.30 / 17.60 %: the noisy sample has
  // no real, square-pixel solution); exact median <= 2e-14, p90 <= 3e-13 except relief 1e-5
  // (6.9e-6: near-double roots); noise median 1.21e-2 / 2.58e-2 / 4.72e-2, p90 0.114 / inf / inf.
  const std::vector<Bound> bounds = {
      {"relief 0.01000", 0.98, 1e-12, 1e-10},
      {"relief 0.00100", 0.978, 1e-12, 1e-10},
      {"relief 0.00010", 0.957, 1e-12, 1e-10},
      {"relief 0.00001", 0.846, 1e-12, 1e-5},
      {"fov 6 deg, 50-500 m", 0.98, 1e-12, 1e-10},
      {"fov 10 deg, 50-500 m", 0.98, 1e-12, 1e-10},
      {"fov 17 deg, 50-500 m", 0.98, 1e-12, 1e-10},
      {"noise 0.5 px", 0.417, 1.5e-2, 0.143, 0.085},
      {"noise 1.0 px", 0.218, 3.2e-2, INFINITY, 0.135},
      {"noise 2.0 px", 0.065, 5.9e-2, INFINITY, 0.20},
  };
  P4PfOptions hidden_variable = LocalizerFocalRange(), macaulay = LocalizerFocalRange();
  hidden_variable.method = P4PfMethod::kHiddenVariable;
  macaulay.method = P4PfMethod::kMacaulay;
  uint64_t seed = 200;
  for (const StressCondition& c : StressConditions()) {
    const Measured hv = Measure(c, 4, seed, [&](const StressProblem& p) { return BestP4PfError(p, hidden_variable); });
    const Measured mac = Measure(c, 4, seed, [&](const StressProblem& p) { return BestP4PfError(p, macaulay); });
    ++seed;
    ExpectWithin("P4Pf hidden", c, hv, bounds);
    ExpectWithin("P4Pf Macaulay", c, mac, bounds);
    EXPECT_GE(hv.success_rate, mac.success_rate - 0.0025) << c.name;
  }
}

}  // namespace
}  // namespace cpfloc
