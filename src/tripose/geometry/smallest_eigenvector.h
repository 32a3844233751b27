// The least-squares null direction of the over-determined 8-point system:
// the unit eigenvector of the smallest eigenvalue of its 9x9 normal matrix.
// Internal to the geometry layer.
#pragma once

#include <Eigen/Core>

namespace tripose::epipolar_internal {

// M symmetric positive semi-definite (A^T A). On success *v is the unit
// eigenvector of M's smallest eigenvalue (sign arbitrary). False when M is
// not finite or has no positive trace, or when the direction is not unique:
// the second-smallest eigenvalue is not above 1e-12 of the largest.
//   Fast path: inverse iteration. M - tau I, tau = 1e-12 trace(M), is
//   factored (LDLT); its inertia certifies uniqueness (at most one negative
//   pivot: the second-smallest eigenvalue is at least tau >= 1e-12 of the
//   largest). Where that converges slowly, a second factorization at the
//   iterate's Rayleigh quotient (exactly one eigenvalue below it) finishes.
//   A step is converged when it changes v by at most 1e-13 and by at most a
//   quarter of the step before, or by at most 1e-15; the converged
//   eigenvalue is certified the smallest by the inertia and the residual.
//   Otherwise (two or more negative pivots, a zero pivot, no convergence,
//   no certificate) the full eigendecomposition decides, as it always did.
// *used_eigensolver (optional) says which path gave the answer.
bool SmallestEigenvector9(const Eigen::Matrix<double, 9, 9>& M, Eigen::Matrix<double, 9, 1>* v,
                          bool* used_eigensolver = nullptr);

// The full eigendecomposition alone (the reference for the fast path).
bool SmallestEigenvector9ByEigensolver(const Eigen::Matrix<double, 9, 9>& M, Eigen::Matrix<double, 9, 1>* v);

}  // namespace tripose::epipolar_internal
