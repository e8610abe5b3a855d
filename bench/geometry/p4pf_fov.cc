// P4Pf (4 points) focal error against the horizontal field of view, exact and with 0.5 px noise:
// 1600 px wide images, the camera at 5 x (focal / width) metres from points with +-10 % depth
// relief, i.e. the same relative relief at every field of view. Separates the solver's numerical
// conditioning (exact data) from its noise sensitivity (issue 17).
//
// p4pf_fov   (one line per field of view and noise level)
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>
#include <vector>

#include "geometry/solvers/p4pf.h"
#include "geometry/synthetic.h"

namespace {

constexpr int kTrials = 2000;
constexpr double kWidth = 1600.0;

}  // namespace

int main() {
  std::mt19937_64 rng(7);
  for (const double factor : {0.7, 1.0, 2.0, 3.0, 5.2, 8.0}) {
    const double focal = factor * kWidth, half_tan = 0.5 * kWidth / focal;
    for (const double noise_px : {0.0, 0.5}) {
      std::normal_distribution<double> noise(0.0, noise_px);
      std::uniform_real_distribution<double> unit(-1.0, 1.0), relief(0.9, 1.1);
      std::vector<double> errors;
      int no_solution = 0;
      for (int trial = 0; trial < kTrials; ++trial) {
        const cpfloc::CameraPose truth = cpfloc::testing::RandomPose(rng);
        Eigen::Vector2d points2d[4];
        Eigen::Vector3d points3d[4];
        for (int i = 0; i < 4; ++i) {
          const double z = 5.0 * factor * relief(rng);
          const Eigen::Vector3d cam(unit(rng) * half_tan * z, unit(rng) * 0.75 * half_tan * z, z);
          points3d[i] = truth.rotation.transpose() * (cam - truth.translation);
          points2d[i] = cpfloc::testing::Project(truth, focal, points3d[i]) +
                        Eigen::Vector2d(noise(rng), noise(rng));
        }
        std::vector<cpfloc::CameraPose> poses;
        std::vector<double> focals;
        cpfloc::SolveP4Pf(points2d, points3d, cpfloc::P4PfOptions(), &poses, &focals);
        if (focals.empty()) {
          ++no_solution;
          continue;
        }
        double best = INFINITY;
        for (const double f : focals) best = std::min(best, std::abs(f - focal) / focal);
        errors.push_back(best);
      }
      std::sort(errors.begin(), errors.end());
      const auto quantile = [&](double q) {
        return errors.empty() ? NAN : errors[std::min(errors.size() - 1, static_cast<size_t>(q * errors.size()))];
      };
      std::printf("FOV %5.1f deg, noise %.1f px: best solution's focal error median %.2e, p90 %.2e; "
                  "no solution %d / %d\n",
                  2.0 * std::atan(half_tan) * 180.0 / M_PI, noise_px, quantile(0.5), quantile(0.9),
                  no_solution, kTrials);
    }
  }
  return 0;
}
