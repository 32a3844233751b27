#include "tripose/calib/fast_triangulation.h"

#include "tripose/core/cpu_dispatch.h"
#include "tripose/geometry/polynomial.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace tripose {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

}  // namespace

int PolynomialRealRoots(const double* c_in, int deg, double* roots, double lo, double hi) {
  if (deg < 1 || deg > kMaxCompanionDegree) return 0;
  double cmax = 0;
  for (int k = 0; k <= deg; ++k) cmax = std::max(cmax, std::abs(c_in[k]));
  if (!(cmax > 0) || !std::isfinite(cmax)) return 0;
  // A leading coefficient that vanishes to rounding lowers the degree (g(t)
  // loses degrees when an epipole is at infinity).
  while (deg > 0 && !(std::abs(c_in[deg]) > 1e-14 * cmax)) --deg;
  if (deg == 0) return 0;
  if (std::isfinite(lo) && std::isfinite(hi)) return RealPolynomialRootsIn(c_in, deg, lo, hi, roots);
  return RealPolynomialRoots(c_in, deg, roots);
}

FastOptimalTriangulator::FastOptimalTriangulator(const Eigen::Matrix3d& R, const Eigen::Vector3d& t) : R_(R), t_(t) {
  Eigen::Matrix3d tx;
  tx << 0, -t.z(), t.y(), t.z(), 0, -t.x(), -t.y(), t.x(), 0;
  E_ = tx * R;
  e1_ = R.transpose() * t;  // E e1 = t x (R R^T t) = 0
  e2_ = t;                  // E^T e2 = R^T (t x t)... = 0
  ok_ = E_.allFinite() && t.norm() > 0;
}

TRIPOSE_HOT_KERNEL bool FastOptimalTriangulator::Correct(const Eigen::Vector2d& x1, const Eigen::Vector2d& x2, Eigen::Vector2d* x1c,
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
  // t = 0 (x1 kept, x2 moved onto its epipolar line) is a candidate too, and
  // it bounds the search: s(t) >= t^2 / (1 + f1^2 t^2), the first image's
  // term alone, which grows with |t|, so every t that beats a cost s* lies
  // in |t| < sqrt(s* / (1 - f1^2 s*)) (when f1^2 s* < 1). With noise-level
  // s* that interval is short, and the roots of g are sought in it only;
  // otherwise everywhere. The minimum is the same either way.
  const double cost0 = cost(0.0);
  if (cost0 < best_cost) {
    best_cost = cost0;
    at_inf = false;
  }
  double roots[6];
  int nr = 0;
  const double bounded = f1s * best_cost;
  if (std::isfinite(best_cost) && bounded < 0.5) {
    const double T = std::sqrt(best_cost / (1.0 - bounded)) * (1.0 + 1e-9) + 1e-300;
    nr = PolynomialRealRoots(g, 6, roots, -T, T);
  } else {
    nr = PolynomialRealRoots(g, 6, roots);
  }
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
