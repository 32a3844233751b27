#include "tripose/geometry/polynomial.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

#include <Eigen/Eigenvalues>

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

// The root of p in [a, b] with p(a), p(b) of opposite signs (one root when
// p is monotone there). Newton steps while they stay inside the bracket and
// shrink the step at least by half; bisection otherwise, so the bracket
// always closes.
double SolveBracketed(const double* c, int n, double a, double b, double pa) {
  double lo = a, hi = b;  // invariant: sign(p(lo)) == sign(pa) != sign(p(hi))
  double x = 0.5 * (a + b);
  double step_old = std::abs(b - a), step = step_old;
  for (int it = 0; it < 400; ++it) {
    double v, d;
    Horner2(c, n, x, &v, &d);
    if (v == 0.0) return x;
    if ((v > 0) == (pa > 0)) lo = x;
    else hi = x;
    const double left = std::min(lo, hi), right = std::max(lo, hi);
    double next;
    const double newton = d != 0.0 ? x - v / d : x;
    if (d != 0.0 && newton > left && newton < right && 2.0 * std::abs(v) < std::abs(step_old * d)) {
      next = newton;
    } else {
      next = 0.5 * (lo + hi);
    }
    step_old = step;
    step = std::abs(next - x);
    if (step <= 2 * kEps * std::abs(next) || right - left <= 2 * kEps * std::max(std::abs(left), std::abs(right)))
      return next;
    x = next;
  }
  return x;
}

int RealRootsRec(const double* c, int n, double bound, double* roots) {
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
    return 2;
  }
  double deriv[kMaxCompanionDegree];
  for (int i = 0; i < n; ++i) deriv[i] = (i + 1) * c[i + 1];
  double crit[kMaxCompanionDegree];
  const int nc = RealRootsRec(deriv, n - 1, bound, crit);
  double pts[kMaxCompanionDegree + 2];
  int np = 0;
  pts[np++] = -bound;
  for (int i = 0; i < nc; ++i)
    if (crit[i] > pts[np - 1] && crit[i] < bound) pts[np++] = crit[i];
  pts[np++] = bound;
  int count = 0;
  double pa = Horner(c, n, pts[0]);
  for (int i = 0; i + 1 < np; ++i) {
    const double a = pts[i], b = pts[i + 1];
    const double pb = Horner(c, n, b);
    const bool a_zero = std::abs(pa) <= 8 * kEps * TermScale(c, n, a);
    const bool b_zero = std::abs(pb) <= 8 * kEps * TermScale(c, n, b);
    if (a_zero) {
      if (count == 0 || roots[count - 1] != a) roots[count++] = a;
    } else if (!b_zero && (pa > 0) != (pb > 0)) {
      roots[count++] = SolveBracketed(c, n, a, b, pa);
    }
    if (b_zero && i + 2 == np) roots[count++] = b;
    pa = pb;
    if (count >= n) break;
  }
  return count;
}

}  // namespace

int RealPolynomialRoots(const double* c, int n, double* roots) {
  if (n < 1 || n > kMaxCompanionDegree || !std::isfinite(c[n]) || c[n] == 0.0) return 0;
  for (int i = 0; i < n; ++i)
    if (!std::isfinite(c[i])) return 0;
  // sigma = max_k |c[n-k] / c[n]|^(1/k): every root has modulus below
  // 2 sigma (Fujiwara's bound), so tau = t / sigma lies in [-2, 2].
  double sigma = 0.0;
  for (int k = 1; k <= n; ++k) sigma = std::max(sigma, std::pow(std::abs(c[n - k] / c[n]), 1.0 / k));
  if (sigma == 0.0) {  // c[n] t^n: the only root is 0
    roots[0] = 0.0;
    return 1;
  }
  if (!(sigma > 1e-150 && sigma < 1e150)) return 0;
  double monic[kMaxCompanionDegree + 1];
  double sk = 1.0 / std::pow(sigma, n);
  for (int i = 0; i < n; ++i, sk *= sigma) monic[i] = c[i] / c[n] * sk;
  monic[n] = 1.0;
  const int count = RealRootsRec(monic, n, 2.0 * (1.0 + 1e-12), roots);
  for (int i = 0; i < count; ++i) roots[i] *= sigma;
  return count;
}

}  // namespace tripose
