#include "tripose/calib/fast_triangulation.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace tripose {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

inline double Horner(const double* c, int deg, double x) {
  double v = c[deg];
  for (int k = deg - 1; k >= 0; --k) v = v * x + c[k];
  return v;
}

// The root of a polynomial monotone on [lo, hi] with a sign change.
double RootInBracket(const double* c, const double* dc, int deg, double lo, double hi, double flo) {
  double x = 0.5 * (lo + hi);
  for (int it = 0; it < 100; ++it) {
    const double fx = Horner(c, deg, x);
    if (fx == 0) return x;
    if ((fx < 0) == (flo < 0)) {
      lo = x;
      flo = fx;
    } else {
      hi = x;
    }
    const double d = Horner(dc, deg - 1, x);
    double next = d != 0 ? x - fx / d : 0.5 * (lo + hi);
    if (!(next > lo && next < hi)) next = 0.5 * (lo + hi);  // Newton left the bracket: bisect
    if (std::abs(next - x) <= 1e-13 * (1.0 + std::abs(x))) return next;
    x = next;
  }
  return x;
}

}  // namespace

int PolynomialRealRoots(const double* c_in, int deg, double* roots) {
  double c[7];
  double cmax = 0;
  for (int k = 0; k <= deg; ++k) {
    c[k] = c_in[k];
    cmax = std::max(cmax, std::abs(c[k]));
  }
  if (!(cmax > 0) || !std::isfinite(cmax)) return 0;
  while (deg > 0 && !(std::abs(c[deg]) > 1e-14 * cmax)) --deg;
  if (deg == 0) return 0;
  if (deg == 1) {
    roots[0] = -c[0] / c[1];
    return 1;
  }
  if (deg == 2) {
    const double a = c[2], b = c[1], cc = c[0];
    const double disc = b * b - 4 * a * cc;
    if (disc < 0) return 0;
    const double q = -0.5 * (b + std::copysign(std::sqrt(disc), b));
    double r1 = q / a, r2 = q != 0 ? cc / q : r1;
    if (r1 > r2) std::swap(r1, r2);
    roots[0] = r1;
    roots[1] = r2;
    return r1 == r2 ? 1 : 2;
  }
  // Critical points: the real roots of the derivative.
  double dc[6];
  for (int k = 1; k <= deg; ++k) dc[k - 1] = k * c[k];
  double crit[6];
  const int nc = PolynomialRealRoots(dc, deg - 1, crit);
  // Cauchy bound on the roots' magnitude.
  double bound = 0;
  for (int k = 0; k < deg; ++k) bound = std::max(bound, std::abs(c[k] / c[deg]));
  bound += 1.0;
  double ends[8];
  int ne = 0;
  ends[ne++] = -bound;
  for (int i = 0; i < nc; ++i)
    if (crit[i] > -bound && crit[i] < bound) ends[ne++] = crit[i];
  ends[ne++] = bound;
  int n = 0;
  double flo = Horner(c, deg, ends[0]);
  for (int i = 0; i + 1 < ne; ++i) {
    const double lo = ends[i], hi = ends[i + 1];
    const double fhi = Horner(c, deg, hi);
    if (flo == 0) {
      if (n == 0 || roots[n - 1] != lo) roots[n++] = lo;
    } else if (fhi != 0 && (flo < 0) != (fhi < 0)) {
      roots[n++] = RootInBracket(c, dc, deg, lo, hi, flo);
    } else if (i + 1 < ne - 1 && std::abs(fhi) <= 1e-12 * cmax) {
      // A (near) double root at a critical point: the polynomial touches zero.
      roots[n++] = hi;
    }
    flo = fhi;
  }
  if (flo == 0 && (n == 0 || roots[n - 1] != ends[ne - 1])) roots[n++] = ends[ne - 1];
  return n;
}

FastOptimalTriangulator::FastOptimalTriangulator(const Eigen::Matrix3d& R, const Eigen::Vector3d& t)
    : R_(R), t_(t) {
  Eigen::Matrix3d tx;
  tx << 0, -t.z(), t.y(), t.z(), 0, -t.x(), -t.y(), t.x(), 0;
  E_ = tx * R;
  e1_ = R.transpose() * t;  // E e1 = t x (R R^T t) = 0
  e2_ = t;                  // E^T e2 = R^T (t x t)... = 0
  ok_ = E_.allFinite() && t.norm() > 0;
}

bool FastOptimalTriangulator::Correct(const Eigen::Vector2d& x1, const Eigen::Vector2d& x2, Eigen::Vector2d* x1c,
                                      Eigen::Vector2d* x2c) const {
  x1c->setConstant(kNaN);
  x2c->setConstant(kNaN);
  if (!ok_ || !x1.allFinite() || !x2.allFinite()) return false;
  const double u1 = x1.x(), v1 = x1.y(), u2 = x2.x(), v2 = x2.y();
  // Epipoles of the translated problem (points at the origin), unit (x, y).
  double e1x = e1_.x() - u1 * e1_.z(), e1y = e1_.y() - v1 * e1_.z(), e1z = e1_.z();
  double e2x = e2_.x() - u2 * e2_.z(), e2y = e2_.y() - v2 * e2_.z(), e2z = e2_.z();
  const double n1 = std::hypot(e1x, e1y), n2 = std::hypot(e2x, e2y);
  if (!(n1 > 1e-14 * std::abs(e1z)) || !(n2 > 1e-14 * std::abs(e2z)) || !(n1 > 0) || !(n2 > 0)) return false;
  e1x /= n1, e1y /= n1, e1z /= n1;
  e2x /= n2, e2y /= n2, e2z /= n2;
  // F'' = R2 T2^-T E T1^-1 R1^T, only its lower-right 2x2 block is needed:
  // with m = T2^-T E T1^-1, F''(i,j) = r2_i^T m r1_j for rows r of R.
  Eigen::Matrix3d T1inv, T2invT;
  T1inv << 1, 0, u1, 0, 1, v1, 0, 0, 1;
  T2invT << 1, 0, 0, 0, 1, 0, u2, v2, 1;
  const Eigen::Matrix3d M = T2invT * E_ * T1inv;
  const Eigen::Vector3d r1y(-e1y, e1x, 0), r2y(-e2y, e2x, 0), z(0, 0, 1);
  double a = r2y.dot(M * r1y), b = r2y.dot(M * z), c = z.dot(M * r1y), d = z.dot(M * z);
  const double scale = std::max(std::max(std::abs(a), std::abs(b)), std::max(std::abs(c), std::abs(d)));
  if (!(scale > 0)) return false;
  a /= scale, b /= scale, c /= scale, d /= scale;
  const double f1 = e1z, f2 = e2z;
  const double f1s = f1 * f1, f2s = f2 * f2;
  // g(t) = t ((at+b)^2 + f2^2 (ct+d)^2)^2 - (ad - bc) (1 + f1^2 t^2)^2 (at+b)(ct+d)
  const double p0 = b * b + f2s * d * d, p1 = 2 * (a * b + f2s * c * d), p2 = a * a + f2s * c * c;
  const double k = a * d - b * c;
  const double s0 = b * d, s1 = a * d + b * c, s2 = a * c;
  double g[7];
  g[0] = -k * s0;
  g[1] = p0 * p0 - k * s1;
  g[2] = 2 * p0 * p1 - k * (s2 + 2 * f1s * s0);
  g[3] = p1 * p1 + 2 * p0 * p2 - k * (2 * f1s * s1);
  g[4] = 2 * p1 * p2 - k * (2 * f1s * s2 + f1s * f1s * s0);
  g[5] = p2 * p2 - k * (f1s * f1s * s1);
  g[6] = -k * (f1s * f1s * s2);
  auto cost = [&](double t) {
    const double atb = a * t + b, ctd = c * t + d;
    const double den = atb * atb + f2s * ctd * ctd;
    return t * t / (1 + f1s * t * t) + (den > 0 ? ctd * ctd / den : (ctd == 0 ? 0.0 : kInf));
  };
  double best_cost = (f1s > 0 ? 1.0 / f1s : kInf) + (p2 > 0 ? c * c / p2 : (c == 0 ? 0.0 : kInf));
  bool at_inf = true;
  double best_t = 0;
  double roots[6];
  const int nr = PolynomialRealRoots(g, 6, roots);
  for (int i = 0; i < nr; ++i) {
    const double ct = cost(roots[i]);
    if (ct < best_cost) {
      best_cost = ct;
      best_t = roots[i];
      at_inf = false;
    }
  }
  if (!std::isfinite(best_cost)) return false;
  double l1x, l1y, l1z, l2x, l2y, l2z;
  if (at_inf) {
    l1x = f1, l1y = 0, l1z = -1;
    l2x = -f2 * c, l2y = a, l2z = c;
  } else {
    const double t = best_t;
    l1x = t * f1, l1y = 1, l1z = -t;
    l2x = -f2 * (c * t + d), l2y = a * t + b, l2z = c * t + d;
  }
  // Closest points to the origin on the lines, then back: x = T^-1 R^T y.
  const double y1x = -l1x * l1z, y1y = -l1y * l1z, y1z = l1x * l1x + l1y * l1y;
  const double y2x = -l2x * l2z, y2y = -l2y * l2z, y2z = l2x * l2x + l2y * l2y;
  if (!(y1z > 0) || !(y2z > 0)) return false;
  // R^T (y) = y.x * (e.x, e.y) + y.y * (-e.y, e.x)
  const double q1x = e1x * y1x - e1y * y1y, q1y = e1y * y1x + e1x * y1y;
  const double q2x = e2x * y2x - e2y * y2y, q2y = e2y * y2x + e2x * y2y;
  *x1c = Eigen::Vector2d(q1x / y1z + u1, q1y / y1z + v1);
  *x2c = Eigen::Vector2d(q2x / y2z + u2, q2y / y2z + v2);
  if (!x1c->allFinite() || !x2c->allFinite()) {
    x1c->setConstant(kNaN);
    x2c->setConstant(kNaN);
    return false;
  }
  return true;
}

bool FastOptimalTriangulator::Triangulate(const Eigen::Vector2d& xa, const Eigen::Vector2d& xb,
                                          Eigen::Vector3d* X) const {
  X->setConstant(kNaN);
  Eigen::Vector2d ca, cb;
  if (!Correct(xa, xb, &ca, &cb)) return false;
  const Eigen::Vector3d h1(ca.x(), ca.y(), 1.0), b(cb.x(), cb.y(), 1.0);
  const Eigen::Vector3d a = R_ * h1;
  const double aa = a.squaredNorm(), bb = b.squaredNorm(), ab = a.dot(b);
  const double det = aa * bb - ab * ab;
  if (!(det > 1e-24 * aa * bb)) return false;
  const double d1 = (-a.dot(t_) * bb + ab * b.dot(t_)) / det;
  *X = d1 * h1;
  return X->allFinite();
}

}  // namespace tripose
