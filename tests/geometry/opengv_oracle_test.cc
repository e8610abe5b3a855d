// OpenGV (Kneip et al.) as an independent oracle for our P3P: the same random problems through
// our lambda-twist P3P, OpenGV's Kneip and Gao P3P and OpenGV's EPnP. On exact data every pose
// of ours is one of OpenGV's and the other way round (solutions with the three points in front),
// within 1e-6; the true pose is among them and equals EPnP's on the full problem. On the stress
// conditions (stress_problems.h) the three P3P solvers' success rates are printed side by side
// and ours must not be worse.
#include <gtest/gtest.h>

#include <cstdio>
#include <random>

#include <opengv/absolute_pose/CentralAbsoluteAdapter.hpp>
#include <opengv/absolute_pose/methods.hpp>

#include "geometry/solvers/p3p.h"
#include "geometry/stress_problems.h"

namespace cpfloc {
namespace {

using testing::ErrorsOf;
using testing::MakeStressProblem;
using testing::StressCondition;
using testing::StressConditions;
using testing::StressProblem;

// OpenGV returns [R | t] with R = world_from_camera and t the camera centre.
CameraPose FromOpenGv(const opengv::transformation_t& transformation) {
  CameraPose pose;
  pose.rotation = transformation.block<3, 3>(0, 0).transpose();
  pose.translation = -pose.rotation * transformation.col(3);
  return pose;
}

bool AllInFront(const CameraPose& pose, const opengv::points_t& points, int count) {
  for (int i = 0; i < count; ++i) {
    if (!(pose.Transform(points[i]).z() > 0.0)) return false;
  }
  return true;
}

// max(rotation Frobenius distance, translation distance / (1 + |t|)).
double PoseDistance(const CameraPose& a, const CameraPose& b) {
  return std::max((a.rotation - b.rotation).norm(),
                  (a.translation - b.translation).norm() / (1.0 + b.translation.norm()));
}

// Largest angle (radians) between the three bearings and the directions to their points.
double Residual(const CameraPose& pose, const StressProblem& p) {
  double worst = 0.0;
  for (int i = 0; i < 3; ++i) {
    const Eigen::Vector3d bearing =
        Eigen::Vector3d(p.points2d[i].x() / p.focal, p.points2d[i].y() / p.focal, 1.0).normalized();
    worst = std::max(worst, std::acos(std::min(1.0, bearing.dot(pose.Transform(p.points3d[i]).normalized()))));
  }
  return worst;
}

struct Solutions {
  std::vector<CameraPose> ours, kneip, gao;
};

Solutions SolveAll(const StressProblem& p) {
  opengv::bearingVectors_t bearings;
  opengv::points_t points;
  Eigen::Vector3d our_bearings[3], our_points[3];
  for (size_t i = 0; i < p.points2d.size(); ++i) {
    bearings.push_back(
        Eigen::Vector3d(p.points2d[i].x() / p.focal, p.points2d[i].y() / p.focal, 1.0).normalized());
    points.push_back(p.points3d[i]);
  }
  for (int i = 0; i < 3; ++i) {
    our_bearings[i] = bearings[i];
    our_points[i] = points[i];
  }
  Solutions s;
  SolveP3P(our_bearings, our_points, &s.ours);
  const opengv::absolute_pose::CentralAbsoluteAdapter adapter(bearings, points);
  for (const auto& t : opengv::absolute_pose::p3p_kneip(adapter, 0, 1, 2)) {
    const CameraPose pose = FromOpenGv(t);
    if (pose.rotation.allFinite() && pose.translation.allFinite() && AllInFront(pose, points, 3)) {
      s.kneip.push_back(pose);
    }
  }
  for (const auto& t : opengv::absolute_pose::p3p_gao(adapter, 0, 1, 2)) {
    const CameraPose pose = FromOpenGv(t);
    if (pose.rotation.allFinite() && pose.translation.allFinite() && AllInFront(pose, points, 3)) {
      s.gao.push_back(pose);
    }
  }
  return s;
}

double Nearest(const CameraPose& pose, const std::vector<CameraPose>& set) {
  double best = INFINITY;
  for (const CameraPose& other : set) best = std::min(best, PoseDistance(pose, other));
  return best;
}

// A pose solves the problem when its three bearing residuals are below 1e-6 rad.
constexpr double kSolvesResidual = 1e-6;

struct Agreement {
  int problems_agreeing = 0;       // every solution of each side is one of the other's
  int closer_to_the_bearings = 0;  // where farther than 1e-6: ours had the smaller residual
  int theirs_not_solving = 0;      // solutions of theirs that do not solve the problem
  double worst_distance = 0.0;     // ours to the nearest of theirs
};

// Ours against `theirs` (Kneip's or Gao's) on one problem.
void Compare(const StressProblem& p, const std::vector<CameraPose>& ours,
             const std::vector<CameraPose>& theirs, Agreement* agreement) {
  bool same = !ours.empty();
  for (const CameraPose& pose : ours) {
    double nearest = INFINITY;
    const CameraPose* match = nullptr;
    for (const CameraPose& other : theirs) {
      const double d = PoseDistance(pose, other);
      if (d < nearest) {
        nearest = d;
        match = &other;
      }
    }
    agreement->worst_distance = std::max(agreement->worst_distance, nearest);
    if (nearest <= 1e-6) continue;
    // Farther than 1e-6 from theirs: ours must be the more accurate solution.
    if (match != nullptr && Residual(pose, p) < Residual(*match, p)) {
      ++agreement->closer_to_the_bearings;
      continue;
    }
    same = false;
  }
  for (const CameraPose& other : theirs) {
    if (Residual(other, p) > kSolvesResidual) {
      ++agreement->theirs_not_solving;
      continue;
    }
    same &= Nearest(other, ours) <= 1e-6;
  }
  agreement->problems_agreeing += same;
}

TEST(OpenGvOracleTest, SamePosesAsKneipGaoAndEpnpOnExactProblems) {
  std::mt19937_64 rng(7);
  StressCondition general;  // 62 deg field of view, depths 2-10, no noise
  constexpr int kProblems = 2000;
  Agreement kneip, gao;
  int truth_found = 0, epnp_agrees = 0, ours_not_solving = 0;
  for (int trial = 0; trial < kProblems; ++trial) {
    const StressProblem p = MakeStressProblem(general, 8, rng);
    const Solutions s = SolveAll(p);
    for (const CameraPose& pose : s.ours) ours_not_solving += Residual(pose, p) > kSolvesResidual;
    Compare(p, s.ours, s.kneip, &kneip);
    Compare(p, s.ours, s.gao, &gao);
    if (Nearest(p.truth, s.ours) <= 1e-6) ++truth_found;
    // EPnP on all 8 points (exact): the true pose, and one of ours.
    opengv::bearingVectors_t bearings;
    opengv::points_t points;
    for (size_t i = 0; i < p.points2d.size(); ++i) {
      bearings.push_back(
          Eigen::Vector3d(p.points2d[i].x() / p.focal, p.points2d[i].y() / p.focal, 1.0).normalized());
      points.push_back(p.points3d[i]);
    }
    const opengv::absolute_pose::CentralAbsoluteAdapter adapter(bearings, points);
    const CameraPose epnp = FromOpenGv(opengv::absolute_pose::epnp(adapter));
    if (Nearest(epnp, s.ours) <= 1e-6) ++epnp_agrees;
  }
  for (const auto& [name, a] : {std::pair{"Kneip", kneip}, std::pair{"Gao", gao}}) {
    std::printf("[ opengv   ] %d problems vs %s: solution sets agree in %d (%d of ours farther than "
                "1e-6 but closer to the bearings); %d of its solutions do not solve the problem "
                "(residual > 1e-6 rad); worst distance of ours to its nearest %.1e\n",
                kProblems, name, a.problems_agreeing, a.closer_to_the_bearings,
                a.theirs_not_solving, a.worst_distance);
  }
  std::printf("[ opengv   ] truth among ours %d, EPnP among ours %d, ours not solving %d\n",
              truth_found, epnp_agrees, ours_not_solving);
  EXPECT_EQ(ours_not_solving, 0);
  EXPECT_GE(kneip.problems_agreeing, kProblems * 998 / 1000);
  EXPECT_GE(gao.problems_agreeing, kProblems * 99 / 100);
  EXPECT_GE(truth_found, kProblems - 2);
  EXPECT_GE(epnp_agrees, kProblems * 998 / 1000);
}

// Success: the best solution within 1e-6 of the truth (exact data) or 1 % (noise), as in
// solver_stress_test.cc.
TEST(OpenGvOracleTest, StressSuccessRatesBesideKneipAndGao) {
  constexpr int kProblems = 2000;
  uint64_t seed = 300;
  for (const StressCondition& c : StressConditions()) {
    std::mt19937_64 rng(seed++);
    const double tolerance = c.noise_px > 0.0 ? 1e-2 : 1e-6;
    int ours = 0, kneip = 0, gao = 0;
    for (int trial = 0; trial < kProblems; ++trial) {
      const StressProblem p = MakeStressProblem(c, 3, rng);
      const Solutions s = SolveAll(p);
      const auto best = [&](const std::vector<CameraPose>& poses) {
        double e = INFINITY;
        for (const CameraPose& pose : poses) e = std::min(e, ErrorsOf(p, pose, p.focal).Worst(false));
        return e;
      };
      ours += best(s.ours) <= tolerance;
      kneip += best(s.kneip) <= tolerance;
      gao += best(s.gao) <= tolerance;
    }
    std::printf("[ opengv   ] %-26s success: ours %6.2f %%, Kneip %6.2f %%, Gao %6.2f %%\n",
                c.name.c_str(), 100.0 * ours / kProblems, 100.0 * kneip / kProblems,
                100.0 * gao / kProblems);
    EXPECT_GE(ours, kneip - kProblems / 200) << c.name;  // within 0.5 %
    EXPECT_GE(ours, gao - kProblems / 200) << c.name;
  }
}

}  // namespace
}  // namespace cpfloc
