// Minimal absolute pose with unknown focal length (P4Pf): square pixels, principal point at the
// image origin (pass centred, undistorted pixel coordinates).
//
// Formulation (the null-space idea of M. Bujnak, Z. Kukelova, T. Pajdla, "A general solution to
// the P4P problem for camera with unknown focal length", CVPR 2008, in the compact form of
// V. Larsson, Z. Kukelova, Y. Zheng, "Making minimal solvers for absolute pose estimation compact
// and robust", ICCV 2017). Our own derivation and implementation:
//   P = diag(1, 1, w) [R | t], w = 1 / f. The 8 equations x_i x (P X_i) = 0 are linear in P's 12
//   entries; four points leave a 4-dim null space P = a1 N1 + a2 N2 + a3 N3 + N4. The left block
//   M = s diag(1, 1, w) R has mutually orthogonal rows (3 quadrics in a1..a3, i.e. the P4P
//   problem with unknown fx, fy, 8 complex solutions) and |m1| = |m2| (square pixels).
//   The 3 orthogonality quadrics are solved by one of two methods (P4PfOptions::method):
//   - kHiddenVariable (default): a hidden-variable resultant, the approach of Z. Kukelova et al.,
//     "Efficient intersection of three quadrics and applications in computer vision", CVPR 2016
//     (our derivation, p4pf.cc): a degree-8 polynomial in one unknown whose real roots give the
//     other two as the null vector of a 3 x 3 polynomial matrix. 2.8x faster than kMacaulay (CPU
//     time, 11.2 vs 31.4 us) with the same success rates (tests/geometry/solver_stress_test.cc,
//     docs/BENCHMARKS.md).
//   - kMacaulay: a degree-4 Macaulay matrix (30 x 35) whose null space holds the monomial
//     vectors of the 8 solutions; the multiplication by a linear form on it is an 8 x 8
//     eigenproblem.
//   Real solutions are polished by Newton steps, then the 4th constraint (aspect ratio
//   |m1| / |m2| = 1) is checked, the pose (det R = +1) and f = sqrt(|m1| |m2|) / |m3|
//   recovered, and solutions with all points in front and f inside [min_focal, max_focal] kept.
//
// Preconditions: finite points; the 3D points not collinear (coplanar points are handled); the 2D
// points distinct and not collinear. Degenerate input yields 0 solutions, never NaN.
#pragma once

#include <vector>

#include <Eigen/Core>

#include "geometry/camera_pose.h"
#include "util/status.h"

namespace cpfloc {

// How the three orthogonality quadrics are solved (both followed by the same Newton polish).
enum class P4PfMethod {
  kHiddenVariable,  // degree-8 resultant in one unknown (default)
  kMacaulay,        // degree-4 Macaulay matrix (30 x 35) and an 8 x 8 eigenproblem
};

struct P4PfOptions {
  // Plausible focal range in pixels (of the centred coordinates passed in).
  double min_focal = 1.0;
  double max_focal = 1e6;
  // Accept a solution of the orthogonality quadrics when | |m1| / |m2| - 1 | is at most this:
  // exactly 0 on exact data; noise makes the P4P-with-fx,fy solution slightly non-square.
  double max_aspect_deviation = 0.1;
  P4PfMethod method = P4PfMethod::kHiddenVariable;

  Status Validate() const;
};

// Clears `poses` and `focals`, then fills them with up to 8 solutions (cam_from_world and focal).
// Returns the number of solutions.
int SolveP4Pf(const Eigen::Vector2d points2d[4], const Eigen::Vector3d points3d[4],
              const P4PfOptions& options, std::vector<CameraPose>* poses,
              std::vector<double>* focals);

}  // namespace cpfloc
