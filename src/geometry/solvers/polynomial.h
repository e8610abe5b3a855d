// Real roots of low-degree polynomials, for the minimal solvers.
#pragma once

namespace cpfloc {

// Real roots of c2 x^2 + c1 x + c0 (degenerates to linear when c2 is negligible). Returns the
// count written to roots[0..1]. Never returns NaN.
int SolveQuadraticReal(double c2, double c1, double c0, double roots[2]);

// Real roots of c3 x^3 + c2 x^2 + c1 x + c0 (degenerates to the quadratic when c3 is negligible
// relative to the other coefficients), each polished by Newton steps. Returns the count.
int SolveCubicReal(double c3, double c2, double c1, double c0, double roots[3]);

}  // namespace cpfloc
