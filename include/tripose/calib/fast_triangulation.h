// Hartley-Sturm optimal two-view triangulation for the paper method's hot
// loop (17 joints x 6 pairs per frame): the same polynomial method as
// geometry/triangulation.h OptimalTriangulator (Hartley & Sturm 1997; H&Z
// algorithm 12.1) with E = [t]x R known in closed form (epipoles e1 = R^T t,
// e2 = t) and the real-root finder of geometry/polynomial.h
// (RealPolynomialRoots: isolation between the real roots of g', recursively
// down to a quadratic, and safeguarded Newton) instead of the eigenvalues of
// the companion matrix. The minimum of the cost s(t) lies at a real root of
// g or at t = infinity, so only real roots are
// candidates. The search is also bounded: t = 0 (the first point kept, the
// second moved onto its epipolar line) is a candidate whose cost s0 bounds
// the first image's term, so the minimum lies in |t| < sqrt(s0 / (1 - f1^2
// s0)); at noise-level costs that interval is short and the roots of g are
// isolated in it only (RealPolynomialRootsIn), with the same minimum.
// Checked against OptimalTriangulator and cv::correctMatches in
// fast_triangulation_test.cc.
#pragma once

#include <limits>

#include <Eigen/Core>

namespace tripose {

// Real roots of c[0] + c[1] x + ... + c[deg] x^deg (deg <= 6), ascending,
// after dropping leading coefficients below 1e-14 of the largest (g loses
// degrees when an epipole is at infinity). Returns their count (a root of
// multiplicity > 1 may be reported once). With finite lo < hi, only the
// roots in (lo, hi) (RealPolynomialRootsIn).
int PolynomialRealRoots(const double* c, int deg, double* roots,
                        double lo = -std::numeric_limits<double>::infinity(),
                        double hi = std::numeric_limits<double>::infinity());

class FastOptimalTriangulator {
 public:
  // x_b = R x_a + t (camera b from camera a), normalised coordinates.
  FastOptimalTriangulator(const Eigen::Matrix3d& R, const Eigen::Vector3d& t);
  // Moves (xa, xb) to the closest pair that satisfies the epipolar
  // constraint; false (NaN) when degenerate (a point at an epipole).
  bool Correct(const Eigen::Vector2d& xa, const Eigen::Vector2d& xb, Eigen::Vector2d* xa_c,
               Eigen::Vector2d* xb_c) const;
  // The corrected rays' intersection in camera a; false (NaN) when degenerate.
  bool Triangulate(const Eigen::Vector2d& xa, const Eigen::Vector2d& xb, Eigen::Vector3d* point_in_a) const;

 private:
  Eigen::Matrix3d R_, E_;
  Eigen::Vector3d t_, e1_, e2_;
  bool ok_ = false;
};

}  // namespace tripose
