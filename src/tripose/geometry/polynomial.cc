#include "tripose/geometry/polynomial.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

#include <Eigen/Eigenvalues>

#include "tripose/core/cpu_dispatch.h"

namespace tripose {

namespace {

constexpr double kEps = std::numeric_limits<double>::epsilon();

}  // namespace

int PolynomialRoots(const double* c, int n, double* re, double* im) {
  if (n < 1 || n > kMaxCompanionDegree || !std::isfinite(c[n]) || c[n] == 0.0) return 0;
  for (int i = 0; i < n; ++i)
    if (!std::isfinite(c[i])) return 0;
  using Companion = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kMaxCompanionDegree, kMaxCompanionDegree>;
  Companion C = Companion::Zero(n, n);
  for (int i = 1; i < n; ++i) C(i, i - 1) = 1.0;
  for (int i = 0; i < n; ++i) C(i, n - 1) = -c[i] / c[n];
  Eigen::EigenSolver<Companion> es;
  es.compute(C, /*computeEigenvectors=*/false);
  if (es.info() != Eigen::Success) return 0;
  for (int i = 0; i < n; ++i) re[i] = es.eigenvalues()(i).real(), im[i] = es.eigenvalues()(i).imag();
  return n;
}

namespace {

inline double Horner(const double* c, int n, double x) {
  double v = c[n];
  for (int k = n - 1; k >= 0; --k) v = v * x + c[k];
  return v;
}

inline void Horner2(const double* c, int n, double x, double* v, double* d) {
  double pv = c[n], pd = 0.0;
  for (int k = n - 1; k >= 0; --k) {
    pd = pd * x + pv;
    pv = pv * x + c[k];
  }
  *v = pv;
  *d = pd;
}

// Magnitude of the terms at x, for "zero to rounding" tests.
inline double TermScale(const double* c, int n, double x) {
  double s = 0.0, xk = 1.0;
  const double ax = std::abs(x);
  for (int k = 0; k <= n; ++k, xk *= ax) s += std::abs(c[k]) * xk;
  return s;
}

// p(x) and p''(x) / 2.
inline void HornerCurvature(const double* c, int n, double x, double* v, double* half_d2) {
  double pv = c[n], pd = 0.0, ph = 0.0;
  for (int k = n - 1; k >= 0; --k) {
    ph = ph * x + pd;
    pd = pd * x + pv;
    pv = pv * x + c[k];
  }
  *v = pv;
  *half_d2 = ph;
}

// The bisection point of [lo, hi]: 0 when the ends differ in sign,
// geometric when they differ by orders of magnitude (the roots of the
// Hartley-Sturm polynomial span several decades), arithmetic otherwise.
// Keeps bisection to a few steps per decade.
inline double Middle(double lo, double hi) {
  if (lo < 0 && hi > 0) return 0.0;
  const double alo = std::abs(lo), ahi = std::abs(hi);
  const double small = std::min(alo, ahi), big = std::max(alo, ahi);
  if (big > 8.0 * small) return std::copysign(std::sqrt(std::max(small, 1e-3 * big) * big), lo + hi);
  return 0.5 * (lo + hi);
}

// The root of p in [lo, hi], where p is monotone and p(lo), p(hi) differ in
// sign; lo_crit / hi_crit say that the end is a critical point (p' = 0).
// Start: from a critical end, the root of the quadratic Taylor model
// p(e) + p''(e)/2 (x - e)^2 (Newton from there would divide by p' = 0);
// otherwise the bisection point. Then Newton steps while they stay inside
// the shrinking bracket and at least halve the step; bisection otherwise.
double SolveBracketed(const double* c, int n, double lo, double hi, double flo, double fhi, bool lo_crit, bool hi_crit,
                      double unit, double rel_tol) {
  double x = Middle(lo, hi);
  const bool from_lo = lo_crit && (!hi_crit || std::abs(flo) < std::abs(fhi));
  if (from_lo || hi_crit) {
    const double e = from_lo ? lo : hi;
    double v, h;
    HornerCurvature(c, n, e, &v, &h);
    const double q = -v / h;
    if (q > 0) {
      const double x0 = from_lo ? e + std::sqrt(q) : e - std::sqrt(q);
      if (x0 > lo && x0 < hi) x = x0;
    }
  }
  double step_old = hi - lo;
  for (int it = 0; it < 200; ++it) {
    double v, d;
    Horner2(c, n, x, &v, &d);
    if (v == 0.0) return x;
    if ((v < 0) == (flo < 0))
      lo = x;
    else
      hi = x;
    const double tol = rel_tol * std::abs(x) + 1e-15 * unit;
    if (d != 0.0 && std::abs(v) <= tol * std::abs(d)) {  // converged: one last Newton step
      const double last = x - v / d;
      return last >= lo && last <= hi ? last : x;
    }
    double next = d != 0.0 ? x - v / d : lo;
    if (!(next > lo && next < hi) || 2.0 * std::abs(next - x) > step_old) next = Middle(lo, hi);
    step_old = std::abs(next - x);
    if (hi - lo <= tol) return next;
    x = next;
  }
  return x;
}

// The real roots of p (degree n, c[n] != 0) in (-bound, bound), ascending,
// to the relative tolerance rel_tol. bound holds every root of p, so it holds
// those of its derivatives too (Gauss-Lucas), and one bound serves the whole
// recursion. The derivatives' roots only split the axis, so they are found
// to 1e-10: p at a critical point is then still exact to rounding (the
// error is quadratic), and the last Newton steps are saved.
int RealRootsRec(const double* c, int n, double bound, double rel_tol, double* roots) {
  if (n == 1) {
    roots[0] = -c[0] / c[1];
    return 1;
  }
  if (n == 2) {
    const double a = c[2], b = c[1], cc = c[0];
    const double disc = b * b - 4 * a * cc;
    if (disc < 0) {
      // A touching root within rounding still counts.
      const double x = -b / (2 * a);
      if (std::abs(Horner(c, 2, x)) <= 8 * kEps * TermScale(c, 2, x)) {
        roots[0] = x;
        return 1;
      }
      return 0;
    }
    const double q = -0.5 * (b + (b >= 0 ? std::sqrt(disc) : -std::sqrt(disc)));
    if (q == 0.0) {  // b = 0 and disc = 0: double root at 0
      roots[0] = 0.0;
      return 1;
    }
    double r0 = q / a, r1 = cc / q;
    if (r0 > r1) std::swap(r0, r1);
    roots[0] = r0;
    roots[1] = r1;
    return r0 == r1 ? 1 : 2;
  }
  double deriv[kMaxCompanionDegree];
  for (int i = 0; i < n; ++i) deriv[i] = (i + 1) * c[i + 1];
  double crit[kMaxCompanionDegree];
  const int nc = RealRootsRec(deriv, n - 1, bound, 1e-10, crit);
  double pts[kMaxCompanionDegree + 2];
  int np = 0;
  pts[np++] = -bound;
  for (int i = 0; i < nc; ++i)
    if (crit[i] > pts[np - 1] && crit[i] < bound) pts[np++] = crit[i];
  pts[np++] = bound;
  // Beyond every root p has the sign of c[n] (times (-1)^n on the left), so
  // the ends need no evaluation unless they bracket a root.
  const double sign_left = (n & 1) ? -c[n] : c[n];
  int count = 0;
  double pa = sign_left;
  for (int i = 0; i + 1 < np; ++i) {
    const double a = pts[i], b = pts[i + 1];
    const bool a_crit = i > 0, b_crit = i + 2 < np;
    const double pb = b_crit ? Horner(c, n, b) : c[n];
    const bool a_zero = a_crit && std::abs(pa) <= 8 * kEps * TermScale(c, n, a);
    const bool b_zero = b_crit && std::abs(pb) <= 8 * kEps * TermScale(c, n, b);
    if (a_zero) {
      if (count == 0 || roots[count - 1] != a) roots[count++] = a;
    } else if (!b_zero && (pa > 0) != (pb > 0)) {
      const double fa = a_crit ? pa : Horner(c, n, a);
      const double fb = b_crit ? pb : Horner(c, n, b);
      roots[count++] = SolveBracketed(c, n, a, b, fa, fb, a_crit, b_crit, bound, rel_tol);
    }
    pa = pb;
    if (count >= n) break;
  }
  return count;
}

// The real roots of p (degree n, c[n] != 0) in the open interval (lo, hi),
// ascending: as RealRootsRec, but the ends need not bound the roots, so p is
// evaluated there; the critical points come from the same recursion on the
// same interval (the roots of p inside are separated by those of p' inside).
TRIPOSE_HOT_KERNEL int RealRootsInRec(const double* c, int n, double lo, double hi, double rel_tol, double* roots) {
  if (n == 1) {
    const double r = -c[0] / c[1];
    if (r > lo && r < hi) {
      roots[0] = r;
      return 1;
    }
    return 0;
  }
  if (n == 2) {
    double all[2];
    const int na = RealRootsRec(c, 2, 0.0, rel_tol, all);  // closed form; the bound is unused at n = 2
    int count = 0;
    for (int i = 0; i < na; ++i)
      if (all[i] > lo && all[i] < hi) roots[count++] = all[i];
    return count;
  }
  double deriv[kMaxCompanionDegree];
  for (int i = 0; i < n; ++i) deriv[i] = (i + 1) * c[i + 1];
  double crit[kMaxCompanionDegree];
  const int nc = RealRootsInRec(deriv, n - 1, lo, hi, 1e-10, crit);
  double pts[kMaxCompanionDegree + 2];
  int np = 0;
  pts[np++] = lo;
  for (int i = 0; i < nc; ++i)
    if (crit[i] > pts[np - 1] && crit[i] < hi) pts[np++] = crit[i];
  pts[np++] = hi;
  const double unit = std::max(std::abs(lo), std::abs(hi));
  int count = 0;
  double pa = Horner(c, n, lo);
  for (int i = 0; i + 1 < np; ++i) {
    const double a = pts[i], b = pts[i + 1];
    const bool a_crit = i > 0, b_crit = i + 2 < np;
    const double pb = Horner(c, n, b);
    const bool a_zero = a_crit && std::abs(pa) <= 8 * kEps * TermScale(c, n, a);
    const bool b_zero = b_crit && std::abs(pb) <= 8 * kEps * TermScale(c, n, b);
    if (a_zero) {
      if (count == 0 || roots[count - 1] != a) roots[count++] = a;
    } else if (!b_zero && pa != 0.0 && pb != 0.0 && (pa > 0) != (pb > 0)) {
      roots[count++] = SolveBracketed(c, n, a, b, pa, pb, a_crit, b_crit, unit, rel_tol);
    }
    pa = pb;
    if (count >= n) break;
  }
  return count;
}

}  // namespace

int RealPolynomialRootsIn(const double* c, int n, double lo, double hi, double* roots) {
  if (n < 1 || n > kMaxCompanionDegree || !std::isfinite(c[n]) || c[n] == 0.0) return 0;
  if (!std::isfinite(lo) || !std::isfinite(hi) || !(lo < hi)) return 0;
  for (int i = 0; i < n; ++i)
    if (!std::isfinite(c[i])) return 0;
  return RealRootsInRec(c, n, lo, hi, 4 * kEps, roots);
}

int RealPolynomialRoots(const double* c, int n, double* roots) {
  if (n < 1 || n > kMaxCompanionDegree || !std::isfinite(c[n]) || c[n] == 0.0) return 0;
  for (int i = 0; i < n; ++i)
    if (!std::isfinite(c[i])) return 0;
  // Fujiwara: every root is shorter than 2 max_k |c[n-k] / c[n]|^(1/k).
  // Each term is rounded up to a power of two, which needs no pow().
  int emax = std::numeric_limits<int>::min();
  for (int k = 1; k <= n; ++k) {
    const double r = std::abs(c[n - k] / c[n]);
    if (r == 0) continue;
    if (!std::isfinite(r)) return 0;
    int e;
    std::frexp(r, &e);                                      // r < 2^e
    const int ek = e >= 0 ? (e + k - 1) / k : -((-e) / k);  // ceil(e / k)
    emax = std::max(emax, ek);
  }
  if (emax == std::numeric_limits<int>::min()) {  // c[n] t^n: the only root is 0
    roots[0] = 0.0;
    return 1;
  }
  if (emax > 500 || emax < -500) return 0;
  const double bound = std::ldexp(2.0, emax) * (1.0 + 1e-12);
  return RealRootsRec(c, n, bound, 4 * kEps, roots);
}

}  // namespace tripose
