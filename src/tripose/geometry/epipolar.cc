#include "tripose/geometry/epipolar.h"

#include "tripose/geometry/epipolar_estimator.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <Eigen/QR>
#include <Eigen/LU>
#include <Eigen/SVD>

#include "tripose/core/cpu_dispatch.h"
#include "tripose/core/error.h"
#include "tripose/geometry/epipolar_batch.h"
#include "tripose/geometry/smallest_eigenvector.h"

namespace tripose {

namespace {

constexpr double kSqrt2 = 1.4142135623730951;

inline bool Finite2(const Eigen::Vector2d& p) { return std::isfinite(p.x()) && std::isfinite(p.y()); }

// The 9-vector of one correspondence: x2^T F x1 = a . vec_rowmajor(F).
inline Eigen::Matrix<double, 9, 1> EpipolarRow(double u1, double v1, double u2, double v2) {
  Eigen::Matrix<double, 9, 1> a;
  a << u2 * u1, u2 * v1, u2, v2 * u1, v2 * v1, v2, u1, v1, 1.0;
  return a;
}

inline Eigen::Matrix3d Denormalize(const Eigen::Matrix<double, 9, 1>& f, double s1, const Eigen::Vector2d& c1,
                                   double s2, const Eigen::Vector2d& c2) {
  Eigen::Matrix3d Fn;
  Fn << f(0), f(1), f(2), f(3), f(4), f(5), f(6), f(7), f(8);
  Eigen::Matrix3d T1, T2;
  T1 << s1, 0, -s1 * c1.x(), 0, s1, -s1 * c1.y(), 0, 0, 1;
  T2 << s2, 0, -s2 * c2.x(), 0, s2, -s2 * c2.y(), 0, 0, 1;
  return T2.transpose() * Fn * T1;
}

// The null vector of the 8x9 system A f = 0 (rank 8), unit length: Gaussian
// elimination with column pivoting (each row's largest entry among the
// columns not yet pivoted on is its pivot: partial pivoting of A^T), with
// whole-row updates of fixed length (no column swaps), then back
// substitution with the one column never pivoted on set to 1. False when the
// last pivot is below 1e-10 of the first (rank < 8, as the pivoted QR it
// replaces tested R(7,7) against R(0,0)). A fraction of the cost of a
// pivoted Householder QR of A^T.
TRIPOSE_HOT_KERNEL bool NullVector8x9(double A[8][9], Eigen::Matrix<double, 9, 1>* f) {
  int pivot_col[8];
  double pivot_inv[8];
  double mask[9] = {1, 1, 1, 1, 1, 1, 1, 1, 1};  // 1: column not pivoted on yet
  double first = 0.0, last = 0.0;
  for (int k = 0; k < 8; ++k) {
    // The largest |entry| among the free columns: a reduction tree (short
    // dependency chains), then the first column that attains it.
    double v[9];
    for (int j = 0; j < 9; ++j) v[j] = mask[j] * std::abs(A[k][j]) - (1.0 - mask[j]);
    const double m01 = std::max(v[0], v[1]), m23 = std::max(v[2], v[3]), m45 = std::max(v[4], v[5]),
                 m67 = std::max(v[6], v[7]);
    const double best = std::max(std::max(std::max(m01, m23), std::max(m45, m67)), v[8]);
    if (!(best > 0) || !std::isfinite(best)) return false;
    int pc = 8;
    for (int j = 7; j >= 0; --j) pc = v[j] == best ? j : pc;
    if (k == 0) first = best;
    last = best;
    mask[pc] = 0.0;
    pivot_col[k] = pc;
    const double inv = 1.0 / A[k][pc];
    pivot_inv[k] = inv;
    for (int i = k + 1; i < 8; ++i) {
      const double m = A[i][pc] * inv;
      for (int j = 0; j < 9; ++j) A[i][j] -= m * A[k][j];
      A[i][pc] = 0.0;
    }
  }
  if (!(last > 1e-10 * first)) return false;
  double y[9];
  for (int j = 0; j < 9; ++j) y[j] = mask[j];  // the one free column: 1
  for (int k = 7; k >= 0; --k) {
    const int pc = pivot_col[k];
    double acc = 0.0;
    for (int j = 0; j < 9; ++j) acc += A[k][j] * y[j];  // y[pc] is still 0
    y[pc] = -acc * pivot_inv[k];
  }
  double norm2 = 0.0;
  for (int j = 0; j < 9; ++j) norm2 += y[j] * y[j];
  const double inv_norm = 1.0 / std::sqrt(norm2);
  if (!std::isfinite(inv_norm)) return false;
  for (int j = 0; j < 9; ++j) (*f)(j) = y[j] * inv_norm;
  return true;
}

}  // namespace

TRIPOSE_HOT_KERNEL Eigen::Matrix3d ProjectToRank2(const Eigen::Matrix3d& F) {
  // The closest rank-2 matrix (Frobenius) removes the smallest singular
  // direction: F (I - v v^T), v the right singular vector of the smallest
  // singular value, i.e. the eigenvector of M = F^T F (F scaled to a unit
  // largest entry) of its smallest eigenvalue. That eigenvalue is the
  // smallest root of the characteristic cubic q(l) = l^3 - c2 l^2 + c1 l - c0;
  // on [0, l_min] q is increasing and concave (l_min <= trace / 3), so Newton
  // from 0 climbs to it monotonically. v is then the largest cross product of
  // two rows of M - l_min I. When the two smallest eigenvalues are too close
  // for that (or anything is not finite), an SVD does it.
  const double scale = F.cwiseAbs().maxCoeff();
  if (!(scale > 0) || !std::isfinite(scale)) return F;
  const Eigen::Matrix3d Fs = F / scale;
  const Eigen::Matrix3d M = Fs.transpose() * Fs;
  const double c2 = M.trace();
  const double c1 = M(0, 0) * M(1, 1) - M(0, 1) * M(0, 1) + M(0, 0) * M(2, 2) - M(0, 2) * M(0, 2) +
                    M(1, 1) * M(2, 2) - M(1, 2) * M(1, 2);
  const double det = Fs.determinant();
  const double c0 = det * det;
  double l = 0.0;
  bool converged = false;
  for (int it = 0; it < 40; ++it) {
    const double q = ((l - c2) * l + c1) * l - c0;
    const double dq = (3.0 * l - 2.0 * c2) * l + c1;
    if (!(dq > 0)) break;
    const double step = -q / dq;
    if (!(step >= 0)) {  // rounding past the root
      converged = true;
      break;
    }
    l += step;
    if (step <= 1e-15 * c2 + 1e-300) {
      converged = true;
      break;
    }
  }
  if (converged) {
    Eigen::Matrix3d N = M;
    N.diagonal().array() -= l;
    const Eigen::Vector3d r0 = N.row(0), r1 = N.row(1), r2 = N.row(2);
    const Eigen::Vector3d a = r0.cross(r1), b = r0.cross(r2), c = r1.cross(r2);
    const double na = a.squaredNorm(), nb = b.squaredNorm(), nc = c.squaredNorm();
    const Eigen::Vector3d& best = na >= nb ? (na >= nc ? a : c) : (nb >= nc ? b : c);
    const double nbest = std::max(na, std::max(nb, nc));
    // The cross product of two rows of a matrix whose second eigenvalue is
    // l2 - l_min has a norm of about that gap times the largest eigenvalue.
    if (nbest > 1e-12 * c2 * c2 * c2 * c2 && std::isfinite(nbest)) {
      const Eigen::Vector3d v = best / std::sqrt(nbest);
      return F - (F * v) * v.transpose();
    }
  }
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(F, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Vector3d sv = svd.singularValues();
  sv(2) = 0.0;
  return svd.matrixU() * sv.asDiagonal() * svd.matrixV().transpose();
}

Eigen::Matrix3d EssentialFromPose(const Eigen::Matrix3d& R, const Eigen::Vector3d& t) {
  Eigen::Matrix3d tx;
  tx << 0, -t.z(), t.y(), t.z(), 0, -t.x(), -t.y(), t.x(), 0;
  return tx * R;
}

namespace {

// Hartley's normalisation of the points idx[0..n) (all of 0..n when idx is
// null), weighted: centroids c and mean distances d to them (each image's
// frame is y = sqrt 2 (x - c) / d); *count = points with positive weight.
// False for a non-finite or negative weight, a non-finite point of positive
// weight, fewer than 8 such points, or coincident points.
bool HartleyFrame(const Eigen::Vector2d* x1, const Eigen::Vector2d* x2, const double* w, const int* idx, int n,
                  Eigen::Vector2d* c1, Eigen::Vector2d* c2, double* d1, double* d2, int* count) {
  double sw = 0.0;
  int m = 0;
  *c1 = Eigen::Vector2d::Zero();
  *c2 = Eigen::Vector2d::Zero();
  for (int k = 0; k < n; ++k) {
    const int i = idx ? idx[k] : k;
    const double wi = w ? w[i] : 1.0;
    if (!std::isfinite(wi) || wi < 0) return false;
    if (wi == 0) continue;
    if (!Finite2(x1[i]) || !Finite2(x2[i])) return false;
    sw += wi;
    ++m;
    *c1 += wi * x1[i];
    *c2 += wi * x2[i];
  }
  *count = m;
  if (m < 8 || !(sw > 0)) return false;
  *c1 /= sw;
  *c2 /= sw;
  *d1 = 0.0;
  *d2 = 0.0;
  for (int k = 0; k < n; ++k) {
    const int i = idx ? idx[k] : k;
    const double wi = w ? w[i] : 1.0;
    if (wi == 0) continue;
    *d1 += wi * (x1[i] - *c1).norm();
    *d2 += wi * (x2[i] - *c2).norm();
  }
  *d1 /= sw;
  *d2 /= sw;
  const double scale_ref = 1e-12 * (1.0 + c1->norm() + c2->norm());
  return *d1 > scale_ref && *d2 > scale_ref;  // else coincident points
}

}  // namespace

namespace epipolar_internal {

bool SmallestEigenvector9ByEigensolver(const Eigen::Matrix<double, 9, 9>& M, Eigen::Matrix<double, 9, 1>* v) {
  if (!M.allFinite()) return false;
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 9, 9>> eig;
  eig.compute(M);
  if (eig.info() != Eigen::Success) return false;
  const auto& ev = eig.eigenvalues();
  if (!(ev(8) > 0) || !(ev(1) > 1e-12 * ev(8))) return false;
  *v = eig.eigenvectors().col(0);
  return true;
}

bool SmallestEigenvector9(const Eigen::Matrix<double, 9, 9>& M, Eigen::Matrix<double, 9, 1>* v,
                          bool* used_eigensolver) {
  using Mat9 = Eigen::Matrix<double, 9, 9>;
  using Vec9 = Eigen::Matrix<double, 9, 1>;
  if (used_eigensolver) *used_eigensolver = false;
  const double tr = M.trace();
  if (!(tr > 0) || !std::isfinite(tr) || !M.allFinite()) return false;
  auto full = [&]() {
    if (used_eigensolver) *used_eigensolver = true;
    return SmallestEigenvector9ByEigensolver(M, v);
  };
  // M - sigma I factored; the number of M's eigenvalues below sigma
  // (Sylvester: the signs of D), -1 for a zero or non-finite pivot.
  auto factor = [&](double sigma, Eigen::LDLT<Mat9>* f) {
    Mat9 K = M;
    K.diagonal().array() -= sigma;
    f->compute(K);
    if (f->info() != Eigen::Success) return -1;
    int negative = 0;
    for (int i = 0; i < 9; ++i) {
      const double d = f->vectorD()(i);
      if (!(d != 0) || !std::isfinite(d)) return -1;
      negative += d < 0;
    }
    return negative;
  };
  // Inverse iteration with one factorization, linear at the rate q of the
  // two eigenvalues nearest the shift: converged when q (a step's change
  // over the one before) is at most 1/2 and the error left, change q / (1 - q)
  // (no more than the change), is at most 1e-13; or the change is 1e-15.
  auto iterate = [](const Eigen::LDLT<Mat9>& f, int steps, Vec9* x) {
    double prev = std::numeric_limits<double>::infinity();
    for (int k = 0; k < steps; ++k) {
      Vec9 y = f.solve(*x);
      const double norm = y.norm();
      if (!(norm > 0) || !std::isfinite(norm)) return false;
      y /= norm;
      if (y.dot(*x) < 0) y = -y;
      const double change = (y - *x).norm();
      *x = y;
      const double q = k > 0 ? change / prev : 1.0;
      if (change <= 1e-15 || (q <= 0.5 && change * q <= 1e-13 * (1 - q))) return true;
      prev = change;
    }
    return false;
  };
  // The eigenvalue of a converged x (its Rayleigh quotient) is below `bound`
  // by more than the residual.
  auto below = [&](const Vec9& x, double bound) {
    const Vec9 Mx = M * x;
    const double rho = x.dot(Mx);
    return rho + (Mx - rho * x).norm() < bound;
  };
  // 1. Shift tau = 1e-12 trace. At most one eigenvalue below tau: the second
  // smallest is at least tau (>= 1e-12 of the largest), the answer unique.
  const double tau = 1e-12 * tr;
  Eigen::LDLT<Mat9> f;
  const int below_tau = factor(tau, &f);
  if (below_tau < 0 || below_tau > 1) return full();
  Vec9 x = Vec9::Constant(1.0 / 3.0);
  if (iterate(f, 4, &x)) {
    // With nothing below tau the iteration can only converge to the
    // smallest eigenvalue; with one below, the converged one must be it.
    if (below_tau == 0 || below(x, tau)) {
      *v = x;
      return true;
    }
    return full();
  }
  // 2. Slow convergence (the two smallest eigenvalues close): shift to just
  // above x's Rayleigh quotient rho (itself at or above the smallest
  // eigenvalue, and near it): sigma = rho + 1e-10 trace, a margin far above
  // rounding. Exactly one eigenvalue below sigma, and the converged
  // eigenvalue below sigma, make it the smallest; the rate is then
  // (sigma - smallest) / (next - sigma).
  const double sigma = x.dot(M * x) + 1e-10 * tr;
  if (factor(sigma, &f) != 1) return full();
  if (iterate(f, 4, &x) && below(x, sigma)) {
    *v = x;
    return true;
  }
  return full();
}

}  // namespace epipolar_internal

bool EightPointSolve(const Eigen::Vector2d* x1, const Eigen::Vector2d* x2, const double* w, const int* idx, int n,
                     bool essential, Eigen::Matrix3d* F) {
  if (n < 8) return false;
  Eigen::Vector2d c1, c2;
  double d1, d2;
  int count;
  if (!HartleyFrame(x1, x2, w, idx, n, &c1, &c2, &d1, &d2, &count)) return false;
  const double s1 = kSqrt2 / d1, s2 = kSqrt2 / d2;

  Eigen::Matrix<double, 9, 1> f;
  if (count == 8) {
    // Minimal case: the null vector of the 8x9 system (no squaring of A).
    double A[8][9];
    int row = 0;
    for (int k = 0; k < n; ++k) {
      const int i = idx ? idx[k] : k;
      const double wi = w ? w[i] : 1.0;
      if (wi == 0) continue;
      const Eigen::Matrix<double, 9, 1> a = wi * EpipolarRow(s1 * (x1[i].x() - c1.x()), s1 * (x1[i].y() - c1.y()),
                                                             s2 * (x2[i].x() - c2.x()), s2 * (x2[i].y() - c2.y()));
      for (int j = 0; j < 9; ++j) A[row][j] = a(j);
      ++row;
    }
    if (!NullVector8x9(A, &f)) return false;  // rank < 8
  } else {
    Eigen::Matrix<double, 9, 9> M = Eigen::Matrix<double, 9, 9>::Zero();
    for (int k = 0; k < n; ++k) {
      const int i = idx ? idx[k] : k;
      const double wi = w ? w[i] : 1.0;
      if (wi == 0) continue;
      const Eigen::Matrix<double, 9, 1> a = wi * EpipolarRow(s1 * (x1[i].x() - c1.x()), s1 * (x1[i].y() - c1.y()),
                                                             s2 * (x2[i].x() - c2.x()), s2 * (x2[i].y() - c2.y()));
      // A fixed-size outer product (unrolled); a selfadjoint rankUpdate per
      // row went through Eigen's general product dispatch every time.
      M.noalias() += a * a.transpose();
    }
    // False for a second (near) null direction: the solution is not unique.
    if (!epipolar_internal::SmallestEigenvector9(M, &f)) return false;
  }

  Eigen::Matrix3d out;
  if (essential) {
    const Eigen::Matrix3d E = Denormalize(f, s1, c1, s2, c2);
    out = ProjectToEssential(E);
    const double sv = out.norm() / kSqrt2;
    if (!(sv > 0) || !std::isfinite(sv)) return false;
    out /= sv;  // singular values (1, 1, 0)
  } else {
    Eigen::Matrix3d Fn;
    Fn << f(0), f(1), f(2), f(3), f(4), f(5), f(6), f(7), f(8);
    Fn = ProjectToRank2(Fn);
    Eigen::Matrix<double, 9, 1> fr;
    fr << Fn(0, 0), Fn(0, 1), Fn(0, 2), Fn(1, 0), Fn(1, 1), Fn(1, 2), Fn(2, 0), Fn(2, 1), Fn(2, 2);
    out = Denormalize(fr, s1, c1, s2, c2);
    const double norm = out.norm();
    if (!(norm > 0) || !std::isfinite(norm)) return false;
    out /= norm;
  }
  if (!out.allFinite()) return false;
  *F = out;
  return true;
}

namespace {

void CheckSizes(const std::vector<Eigen::Vector2d>& x1, const std::vector<Eigen::Vector2d>& x2,
                const std::vector<double>* weights, const char* who) {
  TRIPOSE_CHECK(x1.size() == x2.size(),
                who << ": x1 and x2 must have the same size, got " << x1.size() << " and " << x2.size());
  TRIPOSE_CHECK(
      weights == nullptr || weights->size() == x1.size(),
      who << ": weights must have one entry per correspondence (" << x1.size() << "), got " << weights->size());
  TRIPOSE_CHECK(x1.size() < static_cast<size_t>(std::numeric_limits<int>::max()),
                who << ": too many correspondences (" << x1.size() << ")");
}

}  // namespace

bool EightPointFundamental(const std::vector<Eigen::Vector2d>& x1, const std::vector<Eigen::Vector2d>& x2,
                           Eigen::Matrix3d* F, const std::vector<double>* weights) {
  CheckSizes(x1, x2, weights, "EightPointFundamental");
  return EightPointSolve(x1.data(), x2.data(), weights ? weights->data() : nullptr, nullptr,
                         static_cast<int>(x1.size()), false, F);
}

bool EightPointEssential(const std::vector<Eigen::Vector2d>& x1, const std::vector<Eigen::Vector2d>& x2,
                         Eigen::Matrix3d* E, const std::vector<double>* weights) {
  CheckSizes(x1, x2, weights, "EightPointEssential");
  return EightPointSolve(x1.data(), x2.data(), weights ? weights->data() : nullptr, nullptr,
                         static_cast<int>(x1.size()), true, E);
}

namespace {

// Sampson terms shared by the error and the reweighting.
inline void SampsonParts(const Eigen::Matrix3d& F, const Eigen::Vector2d& x1, const Eigen::Vector2d& x2, double* num,
                         double* den) {
  const double u1 = x1.x(), v1 = x1.y(), u2 = x2.x(), v2 = x2.y();
  const double l0 = F(0, 0) * u1 + F(0, 1) * v1 + F(0, 2);  // F x1
  const double l1 = F(1, 0) * u1 + F(1, 1) * v1 + F(1, 2);
  const double l2 = F(2, 0) * u1 + F(2, 1) * v1 + F(2, 2);
  const double m0 = F(0, 0) * u2 + F(1, 0) * v2 + F(2, 0);  // F^T x2
  const double m1 = F(0, 1) * u2 + F(1, 1) * v2 + F(2, 1);
  const double e = u2 * l0 + v2 * l1 + l2;
  *num = e * e;
  *den = l0 * l0 + l1 * l1 + m0 * m0 + m1 * m1;
}

}  // namespace

double SampsonErrorSq(const Eigen::Matrix3d& F, const Eigen::Vector2d& x1, const Eigen::Vector2d& x2) {
  double num, den;
  SampsonParts(F, x1, x2, &num, &den);
  if (std::isnan(num) || std::isnan(den)) return std::numeric_limits<double>::quiet_NaN();
  if (den > 0) return num / den;
  return num == 0 ? 0.0 : std::numeric_limits<double>::infinity();
}

namespace {

// Points of (x1, x2) (masked) in front of both cameras for x2 = R x1 + t.
int CountInFront(const Eigen::Matrix3d& R, const Eigen::Vector3d& t, const Eigen::Vector2d* x1,
                 const Eigen::Vector2d* x2, int n, const char* mask, int* count_negated_t) {
  constexpr double kMinSin2 = 1e-12;  // squared sine of the minimal ray angle
  int count = 0, count_neg = 0;
  for (int i = 0; i < n; ++i) {
    if (mask && !mask[i]) continue;
    if (!Finite2(x1[i]) || !Finite2(x2[i])) continue;
    const Eigen::Vector3d b(x2[i].x(), x2[i].y(), 1.0);
    const Eigen::Vector3d a = R * Eigen::Vector3d(x1[i].x(), x1[i].y(), 1.0);
    const double aa = a.squaredNorm(), bb = b.squaredNorm(), ab = a.dot(b);
    const double det = aa * bb - ab * ab;  // |a x b|^2
    if (!(det > kMinSin2 * aa * bb)) continue;
    // min |d1 a - d2 b + t|^2 over (d1, d2); for -t both depths change sign.
    const double at = a.dot(t), bt = b.dot(t);
    const double d1 = (-at * bb + ab * bt) / det;
    const double d2 = (aa * bt - ab * at) / det;
    if (d1 > 0 && d2 > 0) ++count;
    if (d1 < 0 && d2 < 0) ++count_neg;
  }
  if (count_negated_t) *count_negated_t = count_neg;
  return count;
}

}  // namespace

void EpipolarEstimatorOptions::Check() const {
  TRIPOSE_CHECK(std::isfinite(threshold) && threshold >= 0,
                "EpipolarEstimatorOptions.threshold: expected a finite value >= 0, got " << threshold);
  TRIPOSE_CHECK(refit_passes >= (refit == EpipolarRefit::kCauchyReweighted ? 1 : 0),
                "EpipolarEstimatorOptions.refit_passes: expected >= "
                    << (refit == EpipolarRefit::kCauchyReweighted ? 1 : 0) << ", got " << refit_passes);
}

template <int S>
EpipolarEstimator<S>::EpipolarEstimator(const Eigen::Vector2d* x1, const Eigen::Vector2d* x2, const double* w, int n,
                                        const EpipolarEstimatorOptions& options)
    : x1_(x1), x2_(x2), w_(w), n_(n), options_(options) {
  options_.Check();
  TRIPOSE_CHECK(n >= 0, "EpipolarEstimator: negative number of correspondences " << n);
  if (options_.refit == EpipolarRefit::kCauchyReweighted) {
    double s = 0.0;
    int m = 0;
    for (int i = 0; i < n; ++i)
      if (Finite2(x1[i]) && Finite2(x2[i])) s += x1[i].squaredNorm() + x2[i].squaredNorm(), ++m;
    scale2_ = 1.0 + (m > 0 ? s / m : 0.0);
  }
  if (S == 8 && !options_.essential && n >= 8) {
    const double* ws = options_.weighted_samples ? w : nullptr;
    row_ok_.assign(static_cast<size_t>(n), 0);
    std::vector<int> ok;
    for (int i = 0; i < n; ++i) {
      const double wi = ws ? ws[i] : 1.0;
      if (!Finite2(x1[i]) || !Finite2(x2[i]) || !std::isfinite(wi) || wi < 0) continue;
      row_ok_[static_cast<size_t>(i)] = 1;
      ok.push_back(i);
    }
    // The set's frame, unweighted (any frame serves the null vector).
    Eigen::Vector2d c1, c2;
    double d1, d2;
    int count;
    if (HartleyFrame(x1, x2, nullptr, ok.data(), static_cast<int>(ok.size()), &c1, &c2, &d1, &d2, &count)) {
      const double s1 = kSqrt2 / d1, s2 = kSqrt2 / d2;
      T1_ << s1, 0, -s1 * c1.x(), 0, s1, -s1 * c1.y(), 0, 0, 1;
      T2_ << s2, 0, -s2 * c2.x(), 0, s2, -s2 * c2.y(), 0, 0, 1;
      set_s1_ = s1;
      set_s2_ = s2;
      set_c1_ = c1;
      set_c2_ = c2;
      rows_.assign(static_cast<size_t>(n) * 9, 0.0);
      for (int i : ok) {
        const double wi = ws ? ws[i] : 1.0;
        const Eigen::Matrix<double, 9, 1> a = wi * EpipolarRow(s1 * (x1[i].x() - c1.x()), s1 * (x1[i].y() - c1.y()),
                                                               s2 * (x2[i].x() - c2.x()), s2 * (x2[i].y() - c2.y()));
        for (int j = 0; j < 9; ++j) rows_[static_cast<size_t>(i) * 9 + j] = a(j);
      }
      minimal_rows_ = true;
    }
  }
}

template <int S>
int EpipolarEstimator<S>::GenerateModels(const std::vector<int>& sample, std::vector<Eigen::Matrix3d>* models) const {
  Eigen::Matrix3d F;
  if (minimal_rows_) {
    double A[8][9];
    for (int k = 0; k < 8; ++k) {
      const int i = sample[static_cast<size_t>(k)];
      if (!row_ok_[static_cast<size_t>(i)]) return 0;
      const double* r = rows_.data() + static_cast<size_t>(i) * 9;
      for (int j = 0; j < 9; ++j) A[k][j] = r[j];
    }
    Eigen::Matrix<double, 9, 1> f;
    if (!NullVector8x9(A, &f)) return 0;
    Eigen::Matrix3d Fn;
    Fn << f(0), f(1), f(2), f(3), f(4), f(5), f(6), f(7), f(8);
    // The null vector does not depend on the frame it is solved in, so the
    // set's frame serves; rank 2 is then enforced in the sample's own Hartley
    // frame, exactly as EightPointSolve does it on the sample alone.
    Eigen::Vector2d c1, c2;
    double d1, d2;
    int count;
    if (!HartleyFrame(x1_, x2_, options_.weighted_samples ? w_ : nullptr, sample.data(), 8, &c1, &c2, &d1, &d2, &count))
      return 0;
    // Sample frame: y = S x with S = [s 0 -s c; 0 s -s c; 0 0 1], s = sqrt 2 / d;
    // x = S^-1 y. The set's Fn is F in the set frame: x2^T T2^T Fn T1 x1.
    Eigen::Matrix3d S1, S2, S1inv, S2inv;
    const double s1 = kSqrt2 / d1, s2 = kSqrt2 / d2;
    S1 << s1, 0, -s1 * c1.x(), 0, s1, -s1 * c1.y(), 0, 0, 1;
    S2 << s2, 0, -s2 * c2.x(), 0, s2, -s2 * c2.y(), 0, 0, 1;
    S1inv << 1 / s1, 0, c1.x(), 0, 1 / s1, c1.y(), 0, 0, 1;
    S2inv << 1 / s2, 0, c2.x(), 0, 1 / s2, c2.y(), 0, 0, 1;
    const Eigen::Matrix3d G = (T2_ * S2inv).transpose() * Fn * (T1_ * S1inv);
    const Eigen::Matrix3d P = ProjectToRank2(G / G.cwiseAbs().maxCoeff());
    F = S2.transpose() * P * S1;
    const double norm = F.norm();
    if (!(norm > 0) || !std::isfinite(norm)) return 0;
    F /= norm;
    if (!F.allFinite()) return 0;
    models->push_back(F);
    return 1;
  }
  if (!EightPointSolve(x1_, x2_, options_.weighted_samples ? w_ : nullptr, sample.data(), S, options_.essential, &F))
    return 0;
  models->push_back(F);
  return 1;
}

namespace {

// The MSAC score of EpipolarEstimator::Score.
TRIPOSE_HOT_KERNEL int MsacSampsonScore(const Eigen::Matrix3d& F, const Eigen::Vector2d* x1_, const Eigen::Vector2d* x2_,
                                        const double* w_, int n_, double th2, double* score) {
  double total = 0.0;
  int inliers = 0;
  // r^2 = num / den <= th2 tested as num <= th2 den (den > 0), so only an
  // inlier costs a division; den = 0 is an inlier only when num = 0 (as
  // SampsonErrorSq's 0 / infinity); NaN never is.
  for (int i = 0; i < n_; ++i) {
    double num, den;
    SampsonParts(F, x1_[i], x2_[i], &num, &den);
    const double wi = w_ ? w_[i] : 1.0;
    if (den > 0 ? num <= th2 * den : num == 0.0) {
      ++inliers;
      total += den > 0 ? wi * (num / den) : 0.0;
    } else {
      total += wi * th2;
    }
  }
  *score = total;
  return inliers;
}

}  // namespace

template <int S>
int EpipolarEstimator<S>::BatchLanes() const {
  if (S != 8 || !minimal_rows_ || !options_.batch || (options_.weighted_samples && w_)) return 0;
  return epipolar_internal::kBatchLanes;
}

template <int S>
void EpipolarEstimator<S>::GenerateAndScoreBatch(const int* samples, int count, double th2, Eigen::Matrix3d* models,
                                                 double* scores, int* inliers, char* ok) const {
  TRIPOSE_CHECK(count >= 1 && count <= BatchLanes(),
                "EpipolarEstimator::GenerateAndScoreBatch: " << count << " samples for " << BatchLanes() << " lanes");
  epipolar_internal::BatchData d;
  d.rows = rows_.data();
  d.row_ok = row_ok_.data();
  d.x1 = x1_;
  d.x2 = x2_;
  d.w = w_;
  d.n = n_;
  d.set_s1 = set_s1_;
  d.set_s2 = set_s2_;
  d.set_c1 = set_c1_;
  d.set_c2 = set_c2_;
  epipolar_internal::EightPointBatch(d, samples, count, th2, models, scores, inliers, ok);
}

template <int S>
int EpipolarEstimator<S>::Score(const Eigen::Matrix3d& F, double th2, double* score) const {
  return MsacSampsonScore(F, x1_, x2_, w_, n_, th2, score);
}

template <int S>
bool EpipolarEstimator<S>::IsInlier(const Eigen::Matrix3d& F, int i, double th2) const {
  return SampsonErrorSq(F, x1_[i], x2_[i]) <= th2;
}

template <int S>
bool EpipolarEstimator<S>::Refine(const std::vector<int>& inliers, Eigen::Matrix3d* F) const {
  switch (options_.refit) {
    case EpipolarRefit::kLinear:
      return EightPointSolve(x1_, x2_, w_, inliers.data(), static_cast<int>(inliers.size()), options_.essential, F);
    case EpipolarRefit::kLinearSampson:
      return RefineLinearSampson(inliers, F);
    case EpipolarRefit::kCauchyReweighted:
      return RefineCauchy(inliers, F);
  }
  return false;
}

template <int S>
bool EpipolarEstimator<S>::RefineLinearSampson(const std::vector<int>& inliers, Eigen::Matrix3d* F) const {
  const int m = static_cast<int>(inliers.size());
  Eigen::Matrix3d cur;
  if (!EightPointSolve(x1_, x2_, w_, inliers.data(), m, options_.essential, &cur)) return false;
  scratch_.resize(static_cast<size_t>(n_));
  for (int pass = 0; pass < options_.refit_passes; ++pass) {
    bool degenerate = false;
    for (int i : inliers) {
      double num, den;
      SampsonParts(cur, x1_[i], x2_[i], &num, &den);
      if (!(den > 0)) {
        degenerate = true;  // a point on an epipole: keep the last fit
        break;
      }
      scratch_[static_cast<size_t>(i)] = (w_ ? w_[i] : 1.0) / std::sqrt(den);
    }
    if (degenerate) break;
    Eigen::Matrix3d next;
    if (!EightPointSolve(x1_, x2_, scratch_.data(), inliers.data(), m, options_.essential, &next)) break;
    cur = next;
  }
  *F = cur;
  return true;
}

template <int S>
bool EpipolarEstimator<S>::RefineCauchy(const std::vector<int>& inliers, Eigen::Matrix3d* F) const {
  if (static_cast<int>(inliers.size()) < S) return false;
  const double th2 = options_.threshold * options_.threshold;
  Eigen::Matrix3d cur = *F;
  scratch_.resize(static_cast<size_t>(n_));
  residuals_.resize(inliers.size());
  bool changed = false;
  for (int pass = 0; pass < options_.refit_passes; ++pass) {
    double max_r2 = 0.0;
    for (size_t k = 0; k < inliers.size(); ++k) {
      const int i = inliers[k];
      double num, den;
      SampsonParts(cur, x1_[i], x2_[i], &num, &den);
      const double r2 = (den > 0 && std::isfinite(den) && std::isfinite(num)) ? num / den : -1.0;
      residuals_[k] = r2;
      max_r2 = std::max(max_r2, r2);
    }
    if (max_r2 <= 1e-24 * scale2_) break;  // exact to rounding: nothing to gain
    sorted_ = residuals_;
    const size_t mid = sorted_.size() / 2;
    std::nth_element(sorted_.begin(), sorted_.begin() + mid, sorted_.end());
    const double sigma2 = 1.4826 * 1.4826 * std::max(0.0, sorted_[mid]);
    const double c2 = std::max(th2, 6.25 * sigma2);
    for (size_t k = 0; k < inliers.size(); ++k) {
      const int i = inliers[k];
      const double wi = w_ ? w_[i] : 1.0;
      const double r2 = residuals_[k];
      double row = 0.0;
      if (r2 >= 0) {
        double num, den;
        SampsonParts(cur, x1_[i], x2_[i], &num, &den);
        row = wi / std::sqrt((1.0 + r2 / c2) * den);
      }
      scratch_[static_cast<size_t>(i)] = row;
    }
    Eigen::Matrix3d next;
    if (!EightPointSolve(x1_, x2_, scratch_.data(), inliers.data(), static_cast<int>(inliers.size()),
                         options_.essential, &next))
      break;
    cur = next;
    changed = true;
  }
  if (!changed) return false;
  *F = cur;
  return true;
}

template class EpipolarEstimator<8>;
template class EpipolarEstimator<16>;

namespace {

EpipolarEstimatorOptions GeometryEstimatorOptions(bool essential, double threshold) {
  EpipolarEstimatorOptions o;
  o.essential = essential;
  o.refit = EpipolarRefit::kCauchyReweighted;
  o.refit_passes = 3;
  o.threshold = threshold;
  return o;
}

}  // namespace

FundamentalRansacResult FundamentalRansac(const std::vector<Eigen::Vector2d>& x1,
                                          const std::vector<Eigen::Vector2d>& x2, const RansacOptions& options,
                                          const std::vector<double>* weights) {
  CheckSizes(x1, x2, weights, "FundamentalRansac");
  FundamentalRansacResult result;
  options.Check();
  const EpipolarEstimator<8> est(x1.data(), x2.data(), weights ? weights->data() : nullptr, static_cast<int>(x1.size()),
                                 GeometryEstimatorOptions(false, options.threshold));
  Eigen::Matrix3d F = Eigen::Matrix3d::Zero();
  result.stats = Ransac(est, options, &F);
  if (result.stats.success) result.F = F;
  return result;
}

EssentialRansacResult EssentialRansac(const std::vector<Eigen::Vector2d>& x1, const std::vector<Eigen::Vector2d>& x2,
                                      const RansacOptions& options, const std::vector<double>* weights,
                                      bool refine_pose) {
  CheckSizes(x1, x2, weights, "EssentialRansac");
  EssentialRansacResult result;
  options.Check();
  const EpipolarEstimator<8> est(x1.data(), x2.data(), weights ? weights->data() : nullptr, static_cast<int>(x1.size()),
                                 GeometryEstimatorOptions(true, options.threshold));
  Eigen::Matrix3d E = Eigen::Matrix3d::Zero();
  result.stats = Ransac(est, options, &E);
  if (!result.stats.success) return result;
  result.E = E;
  result.pose_valid = RecoverPoseFromEssential(E, x1, x2, &result.pose, &result.stats.inlier_mask);
  if (!result.pose_valid || !refine_pose) return result;
  RelativePoseRefineOptions ropt;
  ropt.huber_threshold = options.threshold;
  RelativePose refined = result.pose;
  const RelativePoseRefineSummary rs = RefineRelativePose(x1, x2, &refined, ropt, &result.stats.inlier_mask, weights);
  if (!rs.success) return result;
  const Eigen::Matrix3d Er = EssentialFromPose(refined.R, refined.t);
  const double th2 = options.threshold * options.threshold;
  double score = 0.0;
  const int num_inliers = est.Score(Er, th2, &score);
  if (num_inliers < EpipolarEstimator<8>::kSampleSize) return result;
  result.E = Er;
  for (size_t i = 0; i < x1.size(); ++i) result.stats.inlier_mask[i] = est.IsInlier(Er, static_cast<int>(i), th2);
  result.stats.num_inliers = num_inliers;
  result.stats.inlier_ratio = static_cast<double>(num_inliers) / x1.size();
  result.stats.score = score;
  refined.num_in_front = CountInFront(refined.R, refined.t, x1.data(), x2.data(), static_cast<int>(x1.size()),
                                      result.stats.inlier_mask.data(), nullptr);
  result.pose = refined;
  return result;
}

Eigen::Matrix3d ProjectToEssential(const Eigen::Matrix3d& E) {
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(E, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::Vector3d sv = svd.singularValues();
  const double s = 0.5 * (sv(0) + sv(1));
  return svd.matrixU() * Eigen::Vector3d(s, s, 0).asDiagonal() * svd.matrixV().transpose();
}

void DecomposeEssential(const Eigen::Matrix3d& E, Eigen::Matrix3d R[4], Eigen::Vector3d t[4]) {
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(E, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d U = svd.matrixU(), V = svd.matrixV();
  // E = U diag(s, s, 0) V^T; the sign of the third singular vector is free,
  // so make both proper rotations.
  if (U.determinant() < 0) U.col(2) = -U.col(2);
  if (V.determinant() < 0) V.col(2) = -V.col(2);
  Eigen::Matrix3d W;
  W << 0, -1, 0, 1, 0, 0, 0, 0, 1;
  const Eigen::Matrix3d Ra = U * W * V.transpose();
  const Eigen::Matrix3d Rb = U * W.transpose() * V.transpose();
  const Eigen::Vector3d u3 = U.col(2);
  R[0] = Ra, t[0] = u3;
  R[1] = Ra, t[1] = -u3;
  R[2] = Rb, t[2] = u3;
  R[3] = Rb, t[3] = -u3;
}

bool RecoverPoseFromEssential(const Eigen::Matrix3d& E, const Eigen::Vector2d* x1, const Eigen::Vector2d* x2, int n,
                              const char* mask, RelativePose* pose) {
  if (!E.allFinite() || !(E.norm() > 0)) return false;
  Eigen::Matrix3d R[4];
  Eigen::Vector3d t[4];
  DecomposeEssential(E, R, t);
  int count[4];
  count[0] = CountInFront(R[0], t[0], x1, x2, n, mask, &count[1]);  // t[1] = -t[0]
  count[2] = CountInFront(R[2], t[2], x1, x2, n, mask, &count[3]);
  int best = 0;
  for (int s = 1; s < 4; ++s)
    if (count[s] > count[best]) best = s;
  if (count[best] == 0) return false;
  pose->R = R[best];
  pose->t = t[best];
  pose->num_in_front = count[best];
  return true;
}

bool RecoverPoseFromEssential(const Eigen::Matrix3d& E, const std::vector<Eigen::Vector2d>& x1,
                              const std::vector<Eigen::Vector2d>& x2, RelativePose* pose,
                              const std::vector<char>* mask) {
  TRIPOSE_CHECK(x1.size() == x2.size(), "RecoverPoseFromEssential: x1 and x2 must have the same size, got "
                                            << x1.size() << " and " << x2.size());
  TRIPOSE_CHECK(mask == nullptr || mask->size() == x1.size(),
                "RecoverPoseFromEssential: mask must have one entry per correspondence (" << x1.size() << "), got "
                                                                                          << mask->size());
  return RecoverPoseFromEssential(E, x1.data(), x2.data(), static_cast<int>(x1.size()), mask ? mask->data() : nullptr,
                                  pose);
}

// ---------------------------------------------------------------- refinement

void RelativePoseRefineOptions::Check() const {
  TRIPOSE_CHECK(max_iterations >= 0, "RelativePoseRefineOptions.max_iterations: expected >= 0, got " << max_iterations);
  TRIPOSE_CHECK(std::isfinite(huber_threshold) && huber_threshold >= 0,
                "RelativePoseRefineOptions.huber_threshold: expected >= 0, got " << huber_threshold);
}

std::string RelativePoseRefineSummary::BriefReport() const {
  std::ostringstream os;
  os << "relative pose refinement " << (success ? "success" : "FAILED") << ": " << num_residuals << " residuals, "
     << iterations << " iterations, cost " << initial_cost << " -> " << final_cost;
  return os.str();
}

namespace {

Eigen::Matrix3d SkewOf(const Eigen::Vector3d& v) {
  Eigen::Matrix3d S;
  S << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return S;
}

struct PoseProblem {
  const std::vector<Eigen::Vector2d>& x1;
  const std::vector<Eigen::Vector2d>& x2;
  const std::vector<int>& idx;
  const std::vector<double>* weights;
  double huber;

  double Rho(double r2) const {  // 0.5 rho(r^2); Huber: linear beyond the threshold
    if (huber <= 0 || r2 <= huber * huber) return 0.5 * r2;
    return huber * std::sqrt(r2) - 0.5 * huber * huber;
  }
  double RhoWeight(double r2) const {  // IRLS weight rho'(r^2)
    if (huber <= 0 || r2 <= huber * huber) return 1.0;
    return huber / std::sqrt(r2);
  }
  double Cost(const Eigen::Matrix3d& R, const Eigen::Vector3d& t) const {
    const Eigen::Matrix3d E = EssentialFromPose(R, t);
    double c = 0.0;
    for (int i : idx) {
      double num, den;
      SampsonParts(E, x1[i], x2[i], &num, &den);
      if (!(den > 0)) continue;
      c += (weights ? (*weights)[i] : 1.0) * Rho(num / den);
    }
    return c;
  }
};

}  // namespace

RelativePoseRefineSummary RefineRelativePose(const std::vector<Eigen::Vector2d>& x1,
                                             const std::vector<Eigen::Vector2d>& x2, RelativePose* pose,
                                             const RelativePoseRefineOptions& options, const std::vector<char>* mask,
                                             const std::vector<double>* weights) {
  options.Check();
  CheckSizes(x1, x2, weights, "RefineRelativePose");
  TRIPOSE_CHECK(
      mask == nullptr || mask->size() == x1.size(),
      "RefineRelativePose: mask must have one entry per correspondence (" << x1.size() << "), got " << mask->size());
  RelativePoseRefineSummary summary;
  std::vector<int> idx;
  idx.reserve(x1.size());
  for (size_t i = 0; i < x1.size(); ++i) {
    if (mask && !(*mask)[i]) continue;
    if (!Finite2(x1[i]) || !Finite2(x2[i])) continue;
    const double w = weights ? (*weights)[i] : 1.0;
    if (!(w > 0) || !std::isfinite(w)) continue;
    idx.push_back(static_cast<int>(i));
  }
  summary.num_residuals = static_cast<int>(idx.size());
  if (summary.num_residuals < 5 || !pose->R.allFinite() || !pose->t.allFinite() || !(pose->t.norm() > 0))
    return summary;
  Eigen::Matrix3d R = pose->R;
  Eigen::Vector3d t = pose->t.normalized();
  const PoseProblem problem{x1, x2, idx, weights, options.huber_threshold};
  double cost = problem.Cost(R, t);
  summary.initial_cost = summary.final_cost = cost;
  if (!std::isfinite(cost)) return summary;

  double lambda = 1e-4;
  const Eigen::Matrix3d P = Eigen::Vector3d(1, 1, 0).asDiagonal();
  for (int it = 0; it < options.max_iterations; ++it) {
    summary.iterations = it + 1;
    // dE/dp for p = (w (right rotation increment), beta (tangent of t)).
    const Eigen::Vector3d b1 = t.unitOrthogonal(), b2 = t.cross(b1);
    const Eigen::Matrix3d E = EssentialFromPose(R, t);
    Eigen::Matrix3d dE[5];
    const Eigen::Matrix3d tx = SkewOf(t);
    for (int k = 0; k < 3; ++k) dE[k] = tx * R * SkewOf(Eigen::Vector3d::Unit(k));
    dE[3] = SkewOf(b1) * R;
    dE[4] = SkewOf(b2) * R;
    Eigen::Matrix<double, 5, 5> H = Eigen::Matrix<double, 5, 5>::Zero();
    Eigen::Matrix<double, 5, 1> g = Eigen::Matrix<double, 5, 1>::Zero();
    for (int i : idx) {
      const Eigen::Vector3d h1(x1[i].x(), x1[i].y(), 1.0), h2(x2[i].x(), x2[i].y(), 1.0);
      const Eigen::Vector3d a = E * h1, b = E.transpose() * h2;
      const double e = h2.dot(a);
      const double D = a.x() * a.x() + a.y() * a.y() + b.x() * b.x() + b.y() * b.y();
      if (!(D > 0)) continue;
      const double sD = std::sqrt(D);
      const double r = e / sD;
      const Eigen::Vector3d Pa = P * a, Pb = P * b;
      Eigen::Matrix<double, 5, 1> J;
      for (int k = 0; k < 5; ++k) {
        // d r = (h2^T dE h1) / sqrt(D) - e / (2 D^1.5) (2 Pa^T dE h1 + 2 h2^T dE Pb)
        const Eigen::Vector3d m1 = dE[k] * h1;
        const double de = h2.dot(m1);
        const double dD = 2.0 * (Pa.dot(m1) + h2.dot(dE[k] * Pb));
        J(k) = de / sD - 0.5 * e * dD / (D * sD);
      }
      const double w = (weights ? (*weights)[i] : 1.0) * problem.RhoWeight(r * r);
      H.noalias() += w * J * J.transpose();
      g.noalias() += w * r * J;
    }
    bool accepted = false;
    while (lambda < 1e12) {
      Eigen::Matrix<double, 5, 5> A = H;
      A.diagonal() += lambda * H.diagonal().cwiseMax(1e-12 * H.diagonal().maxCoeff());
      const Eigen::Matrix<double, 5, 1> delta = -A.ldlt().solve(g);
      if (!delta.allFinite()) {
        lambda *= 10;
        continue;
      }
      const Eigen::Vector3d w(delta(0), delta(1), delta(2));
      const double angle = w.norm();
      Eigen::Matrix3d dR = Eigen::Matrix3d::Identity();
      if (angle > 0) dR = Eigen::AngleAxisd(angle, w / angle).toRotationMatrix();
      const Eigen::Matrix3d Rn = R * dR;
      const Eigen::Vector3d tn = (t + delta(3) * b1 + delta(4) * b2).normalized();
      const double cn = problem.Cost(Rn, tn);
      if (cn <= cost) {
        const bool converged = cost - cn <= 1e-14 * cost || delta.norm() < 1e-14;
        R = Rn;
        t = tn;
        cost = cn;
        lambda = std::max(1e-10, lambda * 0.3);
        accepted = !converged;
        break;
      }
      lambda *= 10;
    }
    if (!accepted) break;
  }
  summary.final_cost = cost;
  if (!R.allFinite() || !t.allFinite()) return summary;
  pose->R = R;
  pose->t = t;
  pose->num_in_front =
      CountInFront(R, t, x1.data(), x2.data(), static_cast<int>(x1.size()), mask ? mask->data() : nullptr, nullptr);
  summary.success = true;
  return summary;
}

}  // namespace tripose
