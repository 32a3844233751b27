// Triangulation.
//
// Two-view optimal (Hartley & Sturm 1997, "Triangulation", CVIU 68(2);
// Hartley & Zisserman, Algorithm 12.1): move the correspondence to the
// closest pair (in pixel/normalised distance) that satisfies the epipolar
// constraint by minimising a degree-6 polynomial in the epipolar-line
// parameter, then triangulate linearly. Equivalent to
// cv::correctMatches + cv::triangulatePoints.
//   With both points moved to the origin and both epipoles rotated onto
//   the x axis, e1 = (1, 0, f1), e2 = (1, 0, f2), F = [[f1 f2 d, -f2 c, -f2 d],
//   [-f1 b, a, b], [-f1 d, c, d]], the pencil of lines through e1 is
//   l1(t) = (t f1, 1, -t), and the squared distance of both points to their
//   lines is s(t) = t^2 / (1 + f1^2 t^2) + (c t + d)^2 / ((a t + b)^2 +
//   f2^2 (c t + d)^2). Its stationary points are the roots of
//   g(t) = t ((a t + b)^2 + f2^2 (c t + d)^2)^2
//          - (a d - b c) (1 + f1^2 t^2)^2 (a t + b)(c t + d),
//   real roots are found by isolation between critical points
//   (RealPolynomialRoots in polynomial.h: exact up to rounding, no
//   allocation; the companion-matrix QR is unsuited here because g always
//   has a near-double complex pair at +-i/f1, see polynomial.h); s is
//   evaluated at every real root and at t = infinity, and the minimum is kept.
//
// Multi-view: confidence-weighted DLT (each view contributes w * [x P3 - P1;
// y P3 - P2]), then Gauss-Newton refinement of the weighted reprojection
// error, and optionally RANSAC over views to reject a wrong detection.
#pragma once

#include <vector>

#include <Eigen/Core>

namespace tripose {

// Hartley-Sturm correction with the per-F work (epipoles) done once; use it
// when many correspondences share one F. Thread-safe (const) after construction.
class HartleySturm {
 public:
  // How the real roots of g are found: kIsolation (RealPolynomialRoots, the
  // default) or kCompanion (the real parts of all companion-matrix
  // eigenvalues, Eigen::EigenSolver; about 3x slower, same answers).
  enum class RootMethod { kIsolation, kCompanion };
  explicit HartleySturm(const Eigen::Matrix3d& F, RootMethod method = RootMethod::kIsolation);
  // False (outputs NaN) for non-finite input, a degenerate F, or a point
  // exactly at an epipole.
  bool Correct(const Eigen::Vector2d& x1, const Eigen::Vector2d& x2, Eigen::Vector2d* x1_corrected,
               Eigen::Vector2d* x2_corrected) const;

 private:
  Eigen::Matrix3d F_;
  Eigen::Vector3d e1_, e2_;  // right and left epipoles (F e1 = 0, F^T e2 = 0)
  RootMethod method_ = RootMethod::kIsolation;
  bool ok_ = false;
};

// Moves (x1, x2) to the optimal epipolar-consistent pair for F
// (x2^T F x1 = 0). Coordinates are whatever F is expressed in.
// Returns false (outputs NaN) as HartleySturm::Correct.
bool HartleySturmCorrect(const Eigen::Matrix3d& F, const Eigen::Vector2d& x1, const Eigen::Vector2d& x2,
                         Eigen::Vector2d* x1_corrected, Eigen::Vector2d* x2_corrected);

// Linear two-view triangulation (homogeneous DLT) from 3x4 projections:
// the smallest right singular vector of the 4x4 [x1 P1_3 - P1_1; y1 P1_3 -
// P1_2; x2 ...] (as cv::triangulatePoints). NaN when the point is at infinity.
Eigen::Vector3d TriangulateTwoViewLinear(const Eigen::Matrix<double, 3, 4>& P1, const Eigen::Matrix<double, 3, 4>& P2,
                                         const Eigen::Vector2d& x1, const Eigen::Vector2d& x2);

// Hartley-Sturm correction followed by linear triangulation. P1 = [I|0],
// P2 = [R|t], x in normalised coordinates. Returns the point in camera 1;
// NaN when the correction or the triangulation fails.
Eigen::Vector3d TriangulateOptimal(const Eigen::Matrix3d& R, const Eigen::Vector3d& t, const Eigen::Vector2d& x1,
                                   const Eigen::Vector2d& x2);

// TriangulateOptimal for many points of one pair (E = [t]x R computed once).
class OptimalTriangulator {
 public:
  OptimalTriangulator(const Eigen::Matrix3d& R, const Eigen::Vector3d& t);
  // Point in camera 1; false (NaN) on failure. Does not test cheirality.
  bool Triangulate(const Eigen::Vector2d& x1, const Eigen::Vector2d& x2, Eigen::Vector3d* point_in_cam1) const;

 private:
  Eigen::Matrix3d R_;
  Eigen::Vector3d t_;
  HartleySturm hs_;
};

struct ViewObservation {
  Eigen::Matrix<double, 3, 4> P;  // cam_from_world projection in normalised coordinates ([R|t])
  Eigen::Vector2d x;              // normalised (undistorted) coordinates
  double weight = 1.0;            // confidence
  double focal_px = 1.0;          // to report reprojection error in pixels
};

struct TriangulationOptions {
  bool refine = true;             // Gauss-Newton on the weighted reprojection error
  int refine_iterations = 5;      // Gauss-Newton iterations at most
  bool ransac_over_views = true;  // reject a wrong detection when >= 3 views
  double view_outlier_px = 15.0;  // reprojection error that marks a view as an outlier, pixels
  int min_views = 2;              // fewer usable views: invalid
  // The largest angle between two used rays at the point (camera centre to
  // point) must reach this, degrees. Below it the depth is not determined:
  // two cameras at one place (the same camera twice), or a point far away
  // for the baseline. 0 turns the check off.
  double min_angle_deg = 1.0;
  void Check() const;
};

struct TriangulatedPoint {
  Eigen::Vector3d point_in_world = Eigen::Vector3d::Zero();  // metres; NaN when !valid
  bool valid = false;                                        // false: fewer than min_views, or behind the cameras
  double mean_reproj_px = 0.0;                               // over the views used
  unsigned views_used_mask = 0;                              // bit i: observation i used
};

// A view is usable when its x and P are finite and weight > 0. Steps:
//  1. >= 3 usable views and ransac_over_views: every pair of usable views
//     is a minimal sample (exhaustive, so deterministic; at most 32 views);
//     its two-view DLT point, in front of both, scores the views whose
//     reprojection error (|x - pi(P X)| * focal_px) is <= view_outlier_px
//     (MSAC on the weighted squared pixel error); the best consensus set is kept.
//  2. Weighted DLT on the kept views, then Gauss-Newton on
//     sum_i w_i focal_i^2 |x_i - pi(P_i X)|^2 (pixel reprojection error in
//     normalised coordinates, weighted by confidence), with step halving.
//  3. With RANSAC: views are re-classified at the refined point (any usable
//     view within view_outlier_px is used) and, if the set changed, step 2 is
//     redone once.
// Invalid when fewer than min_views are used, the point is not finite, it
// is behind (depth <= 0) any used camera, or no two used rays meet at
// min_angle_deg or more. Throws for more than 32 views.
TriangulatedPoint TriangulateMultiView(const std::vector<ViewObservation>& views, const TriangulationOptions& options);

// Weighted DLT only (no refinement, no view RANSAC): the fast path.
// The 4x4 normal matrix M = sum_i w_i^2 (r_i r_i^T) of the rows above and its
// smallest eigenvector, i.e. the smallest right singular vector of the 2N x 4
// system. With M = [[A, b], [b^T, c]] the eigenvector is (X, 1), (A - l I) X
// = -b, and Newton on l = c + b^T X from l = 0 reaches the smallest
// eigenvalue in 2-3 steps of 3x3 Cholesky (no allocation; a full
// SelfAdjointEigenSolver is the fallback). Views with non-finite data or
// weight <= 0 are skipped. False when fewer than 2 views remain, the solution
// is not unique (A singular: for example all rays on one line), or the point
// is at infinity. Does not test cheirality.
bool TriangulateDLT(const std::vector<ViewObservation>& views, Eigen::Vector3d* point_in_world);
bool TriangulateDLT(const ViewObservation* views, int num_views, Eigen::Vector3d* point_in_world);

// The same from separate arrays (no ViewObservation copies): projections
// P[i], normalised points x[i], weights w[i] (null: all 1).
bool TriangulateDLT(const Eigen::Matrix<double, 3, 4>* P, const Eigen::Vector2d* x, const double* w, int num_views,
                    Eigen::Vector3d* point_in_world);

}  // namespace tripose
