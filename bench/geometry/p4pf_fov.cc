// P4Pf (4 points) focal error against the horizontal field of view, exact and with 0.5 px noise,
// 1600 px wide images, the camera at 5 x factor metres with +-10 % depth relief (the same
// relative relief at every FOV): numerical conditioning versus noise sensitivity (issue 17).
// p4pf_fov   (prints one line per FOV and noise)
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>
#include <vector>
#include "geometry/solvers/p4pf.h"
#include "geometry/synthetic.h"
using namespace cpfloc;
int main() {
  std::mt19937_64 rng(7);
  for (double factor : {0.7, 1.0, 2.0, 3.0, 5.2, 8.0}) {
    const double focal = factor * 1600.0, half_tan = 800.0 / focal;
    for (double noise_px : {0.0, 0.5}) {
      std::normal_distribution<double> noise(0.0, noise_px);
      std::vector<double> errors; int none = 0;
      for (int t = 0; t < 2000; ++t) {
        CameraPose truth = testing::RandomPose(rng);
        Eigen::Vector2d p2[4]; Eigen::Vector3d p3[4];
        std::uniform_real_distribution<double> unit(-1, 1), depth(0.9, 1.1);
        const double d = 5.0 * factor;  // same footprint: distance grows with the focal
        for (int i = 0; i < 4; ++i) {
          const double z = d * depth(rng);
          Eigen::Vector3d cam(unit(rng) * half_tan * z, unit(rng) * half_tan * 0.75 * z, z);
          p3[i] = truth.rotation.transpose() * (cam - truth.translation);
          p2[i] = testing::Project(truth, focal, p3[i]) + Eigen::Vector2d(noise(rng), noise(rng));
        }
        std::vector<CameraPose> poses; std::vector<double> focals;
        P4PfOptions options;
        SolveP4Pf(p2, p3, options, &poses, &focals);
        if (focals.empty()) { ++none; continue; }
        double best = 1e9; for (double f : focals) best = std::min(best, std::abs(f - focal) / focal);
        errors.push_back(best);
      }
      std::sort(errors.begin(), errors.end());
      auto q = [&](double p) { return errors.empty() ? NAN : errors[std::min(errors.size() - 1, size_t(p * errors.size()))]; };
      std::printf("FOV %5.1f deg noise %.1f px: best-solution focal error median %.2e, p90 %.2e; no solution %d / 2000\n",
                  2 * std::atan(half_tan) * 180 / M_PI, noise_px, q(0.5), q(0.9), none);
    }
  }
}
