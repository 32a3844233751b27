#include "tripose/geometry/triangulation.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/SVD>

#include "tripose/core/error.h"
#include "tripose/geometry/polynomial.h"

namespace tripose {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();
inline bool Finite2(const Eigen::Vector2d& p) { return std::isfinite(p.x()) && std::isfinite(p.y()); }

// Horner evaluation of c[0] + c[1] t + ... + c[deg] t^deg and its derivative.
inline void EvalPoly(const double* c, int deg, double t, double* value, double* deriv) {
  double v = c[deg], d = 0.0;
  for (int k = deg - 1; k >= 0; --k) {
    d = d * t + v;
    v = v * t + c[k];
  }
  *value = v;
  *deriv = d;
}

}  // namespace

// ---------------------------------------------------------------- Hartley-Sturm

HartleySturm::HartleySturm(const Eigen::Matrix3d& F, RootMethod method) : F_(F), method_(method) {
  e1_.setConstant(kNaN);
  e2_.setConstant(kNaN);
  if (!F.allFinite() || !(F.norm() > 0)) return;
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(F, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::Vector3d sv = svd.singularValues();
  if (!(sv(1) > 1e-12 * sv(0))) return;  // rank < 2: no unique epipoles
  e1_ = svd.matrixV().col(2);
  e2_ = svd.matrixU().col(2);
  ok_ = true;
}

bool HartleySturm::Correct(const Eigen::Vector2d& x1, const Eigen::Vector2d& x2, Eigen::Vector2d* x1_corrected,
                           Eigen::Vector2d* x2_corrected) const {
  x1_corrected->setConstant(kNaN);
  x2_corrected->setConstant(kNaN);
  if (!ok_ || !Finite2(x1) || !Finite2(x2)) return false;
  const double u1 = x1.x(), v1 = x1.y(), u2 = x2.x(), v2 = x2.y();

  // Move both points to the origin: x' = T x, F' = T2^-T F T1^-1, e' = T e.
  Eigen::Matrix3d T1inv, T2invT;
  T1inv << 1, 0, u1, 0, 1, v1, 0, 0, 1;
  T2invT << 1, 0, 0, 0, 1, 0, u2, v2, 1;
  Eigen::Vector3d e1(e1_.x() - u1 * e1_.z(), e1_.y() - v1 * e1_.z(), e1_.z());
  Eigen::Vector3d e2(e2_.x() - u2 * e2_.z(), e2_.y() - v2 * e2_.z(), e2_.z());
  const double n1 = std::hypot(e1.x(), e1.y()), n2 = std::hypot(e2.x(), e2.y());
  if (!(n1 > 1e-14 * e1.norm()) || !(n2 > 1e-14 * e2.norm())) return false;  // point at the epipole
  e1 /= n1;
  e2 /= n2;
  // Rotate the epipoles onto the x axis: R e = (1, 0, f).
  Eigen::Matrix3d R1, R2;
  R1 << e1.x(), e1.y(), 0, -e1.y(), e1.x(), 0, 0, 0, 1;
  R2 << e2.x(), e2.y(), 0, -e2.y(), e2.x(), 0, 0, 0, 1;
  Eigen::Matrix3d Fr = R2 * T2invT * F_ * T1inv * R1.transpose();
  const double scale = Fr.norm();
  if (!(scale > 0)) return false;
  Fr /= scale;  // s(t) is invariant to the scale of F; keep the numbers O(1)
  const double f1 = e1.z(), f2 = e2.z();
  const double a = Fr(1, 1), b = Fr(1, 2), c = Fr(2, 1), d = Fr(2, 2);

  // g(t) = t P(t)^2 - (ad - bc) Q(t) S(t), P = (at+b)^2 + f2^2 (ct+d)^2,
  // Q = (1 + f1^2 t^2)^2, S = (at+b)(ct+d). Coefficients in ascending order.
  const double f1s = f1 * f1, f2s = f2 * f2;
  const double p0 = b * b + f2s * d * d, p1 = 2 * (a * b + f2s * c * d), p2 = a * a + f2s * c * c;
  const double q0 = p0 * p0, q1 = 2 * p0 * p1, q2 = p1 * p1 + 2 * p0 * p2, q3 = 2 * p1 * p2, q4 = p2 * p2;
  const double k = a * d - b * c;
  const double s0 = b * d, s1 = a * d + b * c, s2 = a * c;
  double g[7];
  g[0] = -k * s0;
  g[1] = q0 - k * s1;
  g[2] = q1 - k * (s2 + 2 * f1s * s0);
  g[3] = q2 - k * (2 * f1s * s1);
  g[4] = q3 - k * (2 * f1s * s2 + f1s * f1s * s0);
  g[5] = q4 - k * (f1s * f1s * s1);
  g[6] = -k * (f1s * f1s * s2);

  auto cost = [&](double t) {
    const double at_b = a * t + b, ct_d = c * t + d;
    const double den = at_b * at_b + f2s * ct_d * ct_d;
    const double second = den > 0 ? ct_d * ct_d / den : (ct_d == 0 ? 0.0 : kInf);
    return t * t / (1 + f1s * t * t) + second;
  };

  // Candidates: t = infinity, then the real part of every root of g.
  double best_t = 0.0;
  bool best_is_inf = false;
  double best_cost = kInf;
  {
    const double den = a * a + f2s * c * c;
    const double c_inf = (f1s > 0 ? 1.0 / f1s : kInf) + (den > 0 ? c * c / den : (c == 0 ? 0.0 : kInf));
    if (c_inf < best_cost) {
      best_cost = c_inf;
      best_is_inf = true;
    }
  }
  double gmax = 0.0;
  for (double v : g) gmax = std::max(gmax, std::abs(v));
  int deg = 6;
  while (deg > 0 && !(std::abs(g[deg]) > 1e-14 * gmax)) --deg;
  if (deg >= 1) {
    double roots[kMaxCompanionDegree], imag[kMaxCompanionDegree];
    const int nr =
        method_ == RootMethod::kCompanion ? PolynomialRoots(g, deg, roots, imag) : RealPolynomialRoots(g, deg, roots);
    for (int i = 0; i < nr; ++i) {
      const double ct = cost(roots[i]);  // companion: real part of every root
      if (ct < best_cost) {
        best_cost = ct;
        best_t = roots[i];
        best_is_inf = false;
      }
    }
  } else {
    const double ct = cost(0.0);  // g constant: only t = 0 and infinity to compare
    if (ct < best_cost) best_cost = ct, best_t = 0.0, best_is_inf = false;
  }
  if (!std::isfinite(best_cost)) return false;
  if (!best_is_inf && deg >= 1) {
    // Newton polish of the chosen root of the full polynomial.
    for (int it = 0; it < 3; ++it) {
      double v, dv;
      EvalPoly(g, 6, best_t, &v, &dv);
      if (!(std::abs(dv) > 0)) break;
      const double t_new = best_t - v / dv;
      double v_new, dv_new;
      EvalPoly(g, 6, t_new, &v_new, &dv_new);
      if (!(std::abs(v_new) < std::abs(v)) || !(cost(t_new) <= best_cost * (1 + 1e-12) + 1e-300)) break;
      best_t = t_new;
      best_cost = std::min(best_cost, cost(t_new));
    }
  }

  // The two lines and their points closest to the origin.
  Eigen::Vector3d l1, l2;
  if (best_is_inf) {
    l1 << f1, 0, -1;
    l2 << -f2 * c, a, c;
  } else {
    const double t = best_t;
    l1 << t * f1, 1, -t;
    l2 << -f2 * (c * t + d), a * t + b, c * t + d;
  }
  const Eigen::Vector3d y1(-l1.x() * l1.z(), -l1.y() * l1.z(), l1.x() * l1.x() + l1.y() * l1.y());
  const Eigen::Vector3d y2(-l2.x() * l2.z(), -l2.y() * l2.z(), l2.x() * l2.x() + l2.y() * l2.y());
  if (!(y1.z() > 0) || !(y2.z() > 0)) return false;
  // Back: x = T^-1 R^T y.
  const Eigen::Vector3d r1 = R1.transpose() * y1, r2 = R2.transpose() * y2;
  *x1_corrected = Eigen::Vector2d(r1.x() / r1.z() + u1, r1.y() / r1.z() + v1);
  *x2_corrected = Eigen::Vector2d(r2.x() / r2.z() + u2, r2.y() / r2.z() + v2);
  if (!Finite2(*x1_corrected) || !Finite2(*x2_corrected)) {
    x1_corrected->setConstant(kNaN);
    x2_corrected->setConstant(kNaN);
    return false;
  }
  return true;
}

bool HartleySturmCorrect(const Eigen::Matrix3d& F, const Eigen::Vector2d& x1, const Eigen::Vector2d& x2,
                         Eigen::Vector2d* x1_corrected, Eigen::Vector2d* x2_corrected) {
  return HartleySturm(F).Correct(x1, x2, x1_corrected, x2_corrected);
}

// ---------------------------------------------------------------- two-view

Eigen::Vector3d TriangulateTwoViewLinear(const Eigen::Matrix<double, 3, 4>& P1, const Eigen::Matrix<double, 3, 4>& P2,
                                         const Eigen::Vector2d& x1, const Eigen::Vector2d& x2) {
  Eigen::Matrix4d A;
  A.row(0) = x1.x() * P1.row(2) - P1.row(0);
  A.row(1) = x1.y() * P1.row(2) - P1.row(1);
  A.row(2) = x2.x() * P2.row(2) - P2.row(0);
  A.row(3) = x2.y() * P2.row(2) - P2.row(1);
  if (!A.allFinite()) return Eigen::Vector3d::Constant(kNaN);
  Eigen::JacobiSVD<Eigen::Matrix4d> svd(A, Eigen::ComputeFullV);
  const Eigen::Vector4d X = svd.matrixV().col(3);
  if (!(std::abs(X(3)) > 1e-14 * X.norm())) return Eigen::Vector3d::Constant(kNaN);
  return X.head<3>() / X(3);
}

namespace {
Eigen::Matrix3d Skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d S;
  S << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return S;
}
}  // namespace

OptimalTriangulator::OptimalTriangulator(const Eigen::Matrix3d& R, const Eigen::Vector3d& t)
    : R_(R), t_(t), hs_(Skew(t) * R) {}

bool OptimalTriangulator::Triangulate(const Eigen::Vector2d& x1, const Eigen::Vector2d& x2,
                                      Eigen::Vector3d* point_in_cam1) const {
  point_in_cam1->setConstant(kNaN);
  Eigen::Vector2d c1, c2;
  if (!hs_.Correct(x1, x2, &c1, &c2)) return false;
  // The corrected rays intersect: solve d2 b = d1 a + t in least squares
  // (the same point as the homogeneous DLT of the corrected pair).
  const Eigen::Vector3d h1(c1.x(), c1.y(), 1.0), b(c2.x(), c2.y(), 1.0);
  const Eigen::Vector3d a = R_ * h1;
  const double aa = a.squaredNorm(), bb = b.squaredNorm(), ab = a.dot(b);
  const double det = aa * bb - ab * ab;
  if (!(det > 1e-24 * aa * bb)) return false;  // parallel rays: at infinity
  const double d1 = (-a.dot(t_) * bb + ab * b.dot(t_)) / det;
  *point_in_cam1 = d1 * h1;
  return point_in_cam1->allFinite();
}

Eigen::Vector3d TriangulateOptimal(const Eigen::Matrix3d& R, const Eigen::Vector3d& t, const Eigen::Vector2d& x1,
                                   const Eigen::Vector2d& x2) {
  Eigen::Vector3d X;
  OptimalTriangulator(R, t).Triangulate(x1, x2, &X);
  return X;
}

// ---------------------------------------------------------------- DLT

namespace {

// Accumulates one view's two DLT rows into the 4x4 normal matrix (lower part).
inline bool AddDltView(const Eigen::Matrix<double, 3, 4>& P, const Eigen::Vector2d& x, double w, Eigen::Matrix4d* M) {
  if (!(w > 0) || !std::isfinite(w) || !Finite2(x)) return false;
  const Eigen::RowVector4d r0 = x.x() * P.row(2) - P.row(0);
  const Eigen::RowVector4d r1 = x.y() * P.row(2) - P.row(1);
  if (!r0.allFinite() || !r1.allFinite()) return false;
  const double w2 = w * w;
  M->noalias() += w2 * (r0.transpose() * r0 + r1.transpose() * r1);
  return true;
}

// Smallest eigenvector of the PSD normal matrix M = [[A, b], [b^T, c]],
// written (X, 1): (A - l I) X = -b and l = c + b^T X. Newton on the secular
// equation f(l) = l - c - b^T X(l) (f' = 1 + |X|^2) from l = 0 converges
// quadratically to the smallest eigenvalue (it lies below the smallest
// eigenvalue of A by interlacing), so X is the homogeneous DLT solution to
// machine precision at the cost of a few 3x3 Cholesky solves. Falls back to
// the full eigen-decomposition when a step leaves the positive-definite range.
bool SolveDltNormal(const Eigen::Matrix4d& M, Eigen::Vector3d* X_out) {
  const Eigen::Matrix3d A = M.topLeftCorner<3, 3>();
  const Eigen::Vector3d b = M.block<3, 1>(0, 3);
  const double c = M(3, 3);
  const double scale = M.trace();
  if (!(scale > 0) || !std::isfinite(scale)) return false;
  Eigen::LLT<Eigen::Matrix3d> llt(A);
  if (llt.info() != Eigen::Success) return false;
  // Degenerate (the point is not determined, e.g. all rays on one line):
  // A has a (near) zero eigenvalue. Pivots of the Cholesky factor bound it.
  const Eigen::Matrix3d L = llt.matrixL();
  const double min_pivot2 = std::min({L(0, 0) * L(0, 0), L(1, 1) * L(1, 1), L(2, 2) * L(2, 2)});
  if (!(min_pivot2 > 1e-12 * scale)) return false;
  Eigen::Vector3d X = -llt.solve(b);
  double lambda = 0.0;
  for (int it = 0; it < 6; ++it) {
    const double f = lambda - c - b.dot(X);
    const double step = -f / (1.0 + X.squaredNorm());
    lambda += step;
    Eigen::LLT<Eigen::Matrix3d> shifted(A - lambda * Eigen::Matrix3d::Identity());
    if (shifted.info() != Eigen::Success) {
      // Should not happen for a PSD M; be safe.
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix4d> eig(M);
      if (eig.info() != Eigen::Success) return false;
      const Eigen::Vector4d h = eig.eigenvectors().col(0);
      if (!(std::abs(h(3)) > 1e-12 * h.norm())) return false;
      X = h.head<3>() / h(3);
      break;
    }
    X = -shifted.solve(b);
    if (std::abs(step) <= 1e-15 * scale) break;
  }
  if (!X.allFinite() || !(X.norm() < 1e12)) return false;  // at infinity
  *X_out = X;
  return true;
}

}  // namespace

bool TriangulateDLT(const Eigen::Matrix<double, 3, 4>* P, const Eigen::Vector2d* x, const double* w, int num_views,
                    Eigen::Vector3d* point_in_world) {
  Eigen::Matrix4d M = Eigen::Matrix4d::Zero();
  int used = 0;
  for (int i = 0; i < num_views; ++i) used += AddDltView(P[i], x[i], w ? w[i] : 1.0, &M);
  if (used < 2) return false;
  return SolveDltNormal(M, point_in_world);
}

bool TriangulateDLT(const ViewObservation* views, int num_views, Eigen::Vector3d* point_in_world) {
  Eigen::Matrix4d M = Eigen::Matrix4d::Zero();
  int used = 0;
  for (int i = 0; i < num_views; ++i) used += AddDltView(views[i].P, views[i].x, views[i].weight, &M);
  if (used < 2) return false;
  return SolveDltNormal(M, point_in_world);
}

bool TriangulateDLT(const std::vector<ViewObservation>& views, Eigen::Vector3d* point_in_world) {
  return TriangulateDLT(views.data(), static_cast<int>(views.size()), point_in_world);
}

// ---------------------------------------------------------------- multi-view

void TriangulationOptions::Check() const {
  TRIPOSE_CHECK(refine_iterations >= 0,
                "TriangulationOptions.refine_iterations: expected >= 0, got " << refine_iterations);
  TRIPOSE_CHECK(std::isfinite(view_outlier_px) && view_outlier_px > 0,
                "TriangulationOptions.view_outlier_px: expected a positive number of pixels, got " << view_outlier_px);
  TRIPOSE_CHECK(min_views >= 2 && min_views <= 32,
                "TriangulationOptions.min_views: expected a value in [2, 32], got " << min_views);
  TRIPOSE_CHECK(std::isfinite(min_angle_deg) && min_angle_deg >= 0 && min_angle_deg < 90,
                "TriangulationOptions.min_angle_deg: expected a value in [0, 90) degrees, got " << min_angle_deg);
}

namespace {

constexpr int kMaxViews = 32;

struct ViewSet {
  int n = 0;             // usable views
  int index[kMaxViews];  // original observation index
  const ViewObservation* obs[kMaxViews];
};

// Depth of X in the camera and its pixel reprojection error (inf when behind).
inline double ReprojPx(const ViewObservation& v, const Eigen::Vector3d& X, double* depth) {
  const Eigen::Vector3d p = v.P.leftCols<3>() * X + v.P.col(3);
  *depth = p.z();
  if (!(p.z() > 0)) return kInf;
  const Eigen::Vector2d r(p.x() / p.z() - v.x.x(), p.y() / p.z() - v.x.y());
  return r.norm() * v.focal_px;
}

bool DltOnSubset(const ViewSet& set, unsigned subset, Eigen::Vector3d* X) {
  Eigen::Matrix<double, 3, 4> P[kMaxViews];
  Eigen::Vector2d x[kMaxViews];
  double w[kMaxViews];
  int m = 0;
  for (int k = 0; k < set.n; ++k) {
    if (!(subset >> k & 1u)) continue;
    P[m] = set.obs[k]->P;
    x[m] = set.obs[k]->x;
    w[m] = set.obs[k]->weight;
    ++m;
  }
  return TriangulateDLT(P, x, w, m, X);
}

// Weighted pixel cost sum_i w_i f_i^2 |r_i|^2 (inf when behind a camera).
double RefineCost(const ViewSet& set, unsigned subset, const Eigen::Vector3d& X) {
  double total = 0.0;
  for (int k = 0; k < set.n; ++k) {
    if (!(subset >> k & 1u)) continue;
    const ViewObservation& v = *set.obs[k];
    const Eigen::Vector3d p = v.P.leftCols<3>() * X + v.P.col(3);
    if (!(p.z() > 0)) return kInf;
    const Eigen::Vector2d r(p.x() / p.z() - v.x.x(), p.y() / p.z() - v.x.y());
    total += v.weight * v.focal_px * v.focal_px * r.squaredNorm();
  }
  return total;
}

void GaussNewton(const ViewSet& set, unsigned subset, int iterations, Eigen::Vector3d* X) {
  double cost = RefineCost(set, subset, *X);
  if (!std::isfinite(cost)) return;
  for (int it = 0; it < iterations; ++it) {
    Eigen::Matrix3d H = Eigen::Matrix3d::Zero();
    Eigen::Vector3d g = Eigen::Vector3d::Zero();
    for (int k = 0; k < set.n; ++k) {
      if (!(subset >> k & 1u)) continue;
      const ViewObservation& v = *set.obs[k];
      const Eigen::Vector3d p = v.P.leftCols<3>() * *X + v.P.col(3);
      const double iz = 1.0 / p.z();
      const double u = p.x() * iz, vv = p.y() * iz;
      Eigen::Matrix<double, 2, 3> J;
      J.row(0) = (v.P.block<1, 3>(0, 0) - u * v.P.block<1, 3>(2, 0)) * iz;
      J.row(1) = (v.P.block<1, 3>(1, 0) - vv * v.P.block<1, 3>(2, 0)) * iz;
      const Eigen::Vector2d r(u - v.x.x(), vv - v.x.y());
      const double wk = v.weight * v.focal_px * v.focal_px;
      H.noalias() += wk * J.transpose() * J;
      g.noalias() += wk * J.transpose() * r;
    }
    Eigen::LDLT<Eigen::Matrix3d> ldlt(H);
    if (ldlt.info() != Eigen::Success) return;
    Eigen::Vector3d delta = -ldlt.solve(g);
    if (!delta.allFinite()) return;
    bool accepted = false;
    for (int half = 0; half < 6; ++half) {
      const Eigen::Vector3d Xn = *X + delta;
      const double cn = RefineCost(set, subset, Xn);
      if (cn <= cost) {
        *X = Xn;
        accepted = cn < cost;
        cost = cn;
        break;
      }
      delta *= 0.5;
    }
    if (!accepted || delta.norm() < 1e-12 * (1.0 + X->norm())) return;
  }
}

bool SolveSubset(const ViewSet& set, unsigned subset, const TriangulationOptions& options, Eigen::Vector3d* X) {
  if (!DltOnSubset(set, subset, X)) return false;
  if (options.refine && options.refine_iterations > 0) GaussNewton(set, subset, options.refine_iterations, X);
  return X->allFinite();
}

unsigned InliersAt(const ViewSet& set, const Eigen::Vector3d& X, double th_px) {
  unsigned mask = 0;
  for (int k = 0; k < set.n; ++k) {
    double depth;
    if (ReprojPx(*set.obs[k], X, &depth) <= th_px) mask |= 1u << k;
  }
  return mask;
}

}  // namespace

TriangulatedPoint TriangulateMultiView(const std::vector<ViewObservation>& views, const TriangulationOptions& options) {
  TRIPOSE_CHECK(views.size() <= static_cast<size_t>(kMaxViews),
                "TriangulateMultiView: at most " << kMaxViews << " views are supported, got " << views.size());
  options.Check();
  TriangulatedPoint out;
  out.point_in_world.setConstant(kNaN);  // stays NaN unless valid
  ViewSet set;
  for (int i = 0; i < static_cast<int>(views.size()); ++i) {
    const ViewObservation& v = views[i];
    if (!(v.weight > 0) || !std::isfinite(v.weight) || !Finite2(v.x) || !v.P.allFinite() || !std::isfinite(v.focal_px))
      continue;
    set.index[set.n] = i;
    set.obs[set.n] = &v;
    ++set.n;
  }
  if (set.n < options.min_views) return out;
  const unsigned all = set.n == 32 ? 0xFFFFFFFFu : ((1u << set.n) - 1u);
  const double th = options.view_outlier_px, th2 = th * th;

  unsigned used = all;
  Eigen::Vector3d X;
  if (options.ransac_over_views && set.n >= 3) {
    // Exhaustive minimal samples: every pair of views.
    double best_cost = kInf;
    unsigned best_mask = 0;
    for (int i = 0; i < set.n; ++i) {
      for (int j = i + 1; j < set.n; ++j) {
        Eigen::Vector3d Xij;
        if (!DltOnSubset(set, (1u << i) | (1u << j), &Xij)) continue;
        double cost = 0.0;
        unsigned mask = 0;
        bool front = true;
        for (int k = 0; k < set.n; ++k) {
          double depth;
          const double e = ReprojPx(*set.obs[k], Xij, &depth);
          if ((k == i || k == j) && !(depth > 0)) {
            front = false;
            break;
          }
          const double w = set.obs[k]->weight;
          if (e <= th) {
            mask |= 1u << k;
            cost += w * e * e;
          } else {
            cost += w * th2;
          }
        }
        if (!front) continue;
        if (cost < best_cost) {
          best_cost = cost;
          best_mask = mask;
        }
      }
    }
    if (best_mask == 0 || __builtin_popcount(best_mask) < 2) return out;
    used = best_mask;
    if (!SolveSubset(set, used, options, &X)) return out;
    const unsigned again = InliersAt(set, X, th);
    if (again != used && __builtin_popcount(again) >= 2) {
      Eigen::Vector3d X2;
      if (SolveSubset(set, again, options, &X2)) {
        used = again;
        X = X2;
      }
    }
  } else {
    if (!SolveSubset(set, used, options, &X)) return out;
  }

  const int num_used = __builtin_popcount(used);
  double sum_px = 0.0;
  unsigned mask_out = 0;
  for (int k = 0; k < set.n; ++k) {
    if (!(used >> k & 1u)) continue;
    double depth;
    const double e = ReprojPx(*set.obs[k], X, &depth);
    if (!(depth > 0)) return out;  // behind a used camera
    sum_px += e;
    mask_out |= 1u << set.index[k];
  }
  if (num_used < options.min_views || !X.allFinite()) return out;
  if (options.min_angle_deg > 0) {
    // The widest pair of rays at X (camera centre C = -R^T t to X).
    const double cos_min = std::cos(options.min_angle_deg * M_PI / 180.0);
    Eigen::Vector3d ray[32];
    int nr = 0;
    for (int k = 0; k < set.n; ++k) {
      if (!(used >> k & 1u)) continue;
      const Eigen::Matrix3d R = set.obs[k]->P.leftCols<3>();
      const Eigen::Vector3d C = -R.transpose() * set.obs[k]->P.col(3);
      ray[nr++] = (X - C).normalized();
    }
    bool wide = false;
    for (int a = 0; a < nr && !wide; ++a)
      for (int b = a + 1; b < nr && !wide; ++b) wide = ray[a].dot(ray[b]) <= cos_min;
    if (!wide) return out;
  }
  out.point_in_world = X;
  out.views_used_mask = mask_out;
  out.mean_reproj_px = sum_px / num_used;
  out.valid = true;
  return out;
}

}  // namespace tripose
