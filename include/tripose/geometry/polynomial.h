// Roots of small real polynomials (used by the Hartley-Sturm triangulation).
//
// PolynomialRoots: all roots, as the eigenvalues of the companion matrix
// (Eigen::EigenSolver; fixed maximum size, no allocation).
// RealPolynomialRoots: the real roots only, by isolation (below); several
// times faster, and unaffected by clusters of complex roots.
//
// p(t) = c[0] + c[1] t + ... + c[n] t^n, n <= 6, c[n] != 0.
#pragma once

namespace tripose {

constexpr int kMaxCompanionDegree = 6;

// Writes the n roots as (re[i], im[i]); returns the number written (n), or
// 0 when the degree is out of range or the leading coefficient is zero or
// not finite.
//
// Near-multiple roots make the QR iteration converge only linearly (about
// 30 iterations instead of 8). The Hartley-Sturm polynomial always has such a
// cluster (a near-double complex pair at +-i/f1 from its (1 + f1^2 t^2)^2
// factor), which is why the triangulation uses RealPolynomialRoots by default.
int PolynomialRoots(const double* c, int n, double* re, double* im);

// Real roots only, ascending, by isolation between the critical points:
// the real roots of p' (recursively, down to the closed-form quadratic)
// split [-B, B] into intervals on which p is monotone; each interval with a
// sign change holds exactly one root. B is Fujiwara's bound
// 2 max_k |c_{n-k} / c_n|^(1/k), each term rounded up to a power of two;
// by Gauss-Lucas it also holds the roots of every derivative. Each root is
// started from the quadratic Taylor model at a critical end of its interval
// and polished by Newton's method, safeguarded by bisection (geometric across
// decades), to full precision; the derivatives' roots only to 1e-10, which
// leaves p at them exact to rounding. A critical point where p vanishes (to
// rounding) is reported as a (double) root. Returns the count (<= n); 0 also
// for invalid input.
int RealPolynomialRoots(const double* c, int n, double* roots);

// The real roots in the open interval (lo, hi) only, ascending, by the same
// isolation restricted to the interval: the critical points inside it (the
// same recursion on the same interval) and p at both ends. Much cheaper than
// RealPolynomialRoots when the interval is short and holds few critical
// points. A root exactly at an end is not reported. Returns the count; 0 also
// for invalid input (lo >= hi, or either not finite).
int RealPolynomialRootsIn(const double* c, int n, double lo, double hi, double* roots);

}  // namespace tripose
