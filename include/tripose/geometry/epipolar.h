// Two-view epipolar geometry on normalised (undistorted, K^-1 applied)
// image coordinates unless stated otherwise.
//
// Fundamental matrix: x2^T F x1 = 0 (x homogeneous pixels). Normalised
// 8-point algorithm (Hartley 1997, "In defense of the eight-point
// algorithm"): Hartley-normalise, solve the 9-vector null space by SVD,
// enforce rank 2. Essential: E = K2^T F K1 (and E = [t]x R for
// x2 = R x1 + t). Decomposition (Hartley & Zisserman 9.6.2) gives four
// (R, t); the cheirality test keeps the one with most points in front of
// both cameras.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include "tripose/geometry/ransac.h"

namespace tripose {

// Normalised 8-point with optional per-correspondence weights (weighted
// least squares rows). Needs >= 8 points. Returns false when degenerate.
//   Rows a_i = w_i kron(x2_i, x1_i) (Hartley-normalised: centroid at 0, mean
//   distance sqrt(2), weighted by w); f = argmin |A f|, |f| = 1: for exactly 8
//   points the null vector of the 8x9 A by column-pivoted QR, otherwise the
//   smallest eigenvector of the 9x9 A^T A. Then rank 2 by SVD (s3 = 0), and
//   F = T2^T F_n T1, scaled to unit Frobenius norm.
// Degenerate (returns false, *F untouched): fewer than 8 points with a
// positive weight, a non-finite coordinate or weight, a negative weight,
// coincident points, or a null space of dimension > 1 (for example all x1
// collinear, or a planar scene).
bool EightPointFundamental(const std::vector<Eigen::Vector2d>& x1, const std::vector<Eigen::Vector2d>& x2,
                           Eigen::Matrix3d* F, const std::vector<double>* weights = nullptr);

// The same linear solve on normalised coordinates, then projected onto the
// essential manifold (singular values (1, 1, 0)). E = [t]x R, x2 = R x1 + t.
bool EightPointEssential(const std::vector<Eigen::Vector2d>& x1, const std::vector<Eigen::Vector2d>& x2,
                         Eigen::Matrix3d* E, const std::vector<double>* weights = nullptr);

// Pointer form used by the estimators: the points idx[0..n) (all of 0..n when
// idx is null) with optional weights w[i] (indexed by datum, not by k).
// essential: project to (1, 1, 0) instead of only enforcing rank 2.
bool EightPointSolve(const Eigen::Vector2d* x1, const Eigen::Vector2d* x2, const double* w, const int* idx, int n,
                     bool essential, Eigen::Matrix3d* F);

// E = [t]x R.
Eigen::Matrix3d EssentialFromPose(const Eigen::Matrix3d& R, const Eigen::Vector3d& t);

// Sampson distance (first-order geometric error) of one correspondence, squared:
//   (x2^T F x1)^2 / ((F x1)_1^2 + (F x1)_2^2 + (F^T x2)_1^2 + (F^T x2)_2^2),
// in the (squared) units of x1/x2. NaN for non-finite input; +inf when the
// denominator vanishes with a non-zero numerator.
double SampsonErrorSq(const Eigen::Matrix3d& F, const Eigen::Vector2d& x1, const Eigen::Vector2d& x2);

struct RelativePose {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();  // cam2_from_cam1
  Eigen::Vector3d t = Eigen::Vector3d::Zero();      // unit norm
  int num_in_front = 0;                             // cheirality count of the chosen solution
};

struct FundamentalRansacResult {
  Eigen::Matrix3d F = Eigen::Matrix3d::Zero();
  RansacStats stats;
};
// 8-point in RANSAC with the Sampson distance as residual. Thresholds are in
// the coordinates of x1/x2 (normalised: the paper uses 3/(f1+f2)).
// Weights (optional, >= 0) scale each datum's MSAC cost and its least-squares
// row. The refit (LO and final) is an iteratively reweighted 8-point started
// from the current model: three passes with rows divided by the Sampson
// denominator (towards the geometric error) and weighted by the Cauchy
// factor 1 / (1 + r^2 / threshold^2) of the Sampson residual r (robust to
// outliers inside a loose LO set). Non-finite points are never inliers.
// stats.success is false with fewer than 8 points or no non-degenerate sample.
FundamentalRansacResult FundamentalRansac(const std::vector<Eigen::Vector2d>& x1,
                                          const std::vector<Eigen::Vector2d>& x2, const RansacOptions& options,
                                          const std::vector<double>* weights = nullptr);

struct EssentialRansacResult {
  Eigen::Matrix3d E = Eigen::Matrix3d::Zero();
  RelativePose pose;        // from RecoverPoseFromEssential on the inliers
  bool pose_valid = false;  // cheirality found a solution
  RansacStats stats;
};
// The same on normalised coordinates with every model projected to the
// essential manifold, then the pose by cheirality on the inliers. Threshold
// in normalised units (pixels / focal). success requires stats.success and
// pose_valid. refine_pose: then RefineRelativePose on the inliers (Huber at
// the threshold), E = [t]x R of the refined pose, and the inlier mask,
// count and score re-evaluated with it.
EssentialRansacResult EssentialRansac(const std::vector<Eigen::Vector2d>& x1, const std::vector<Eigen::Vector2d>& x2,
                                      const RansacOptions& options, const std::vector<double>* weights = nullptr,
                                      bool refine_pose = true);

struct RelativePoseRefineOptions {
  int max_iterations = 20;       // Levenberg-Marquardt iterations at most
  double huber_threshold = 0.0;  // Sampson distance where the Huber loss turns linear (input units); 0: squared loss
  void Check() const;
};
struct RelativePoseRefineSummary {
  int iterations = 0;
  int num_residuals = 0;
  double initial_cost = 0.0;  // 0.5 sum_i w_i rho(r_i^2)
  double final_cost = 0.0;
  bool success = false;  // enough residuals and a finite result (the cost never increases)
  std::string BriefReport() const;
};
// Non-linear refinement of a relative pose on the essential manifold (5
// degrees of freedom: R <- R exp([w]x), t on the unit sphere), minimising the
// weighted (optionally Huber-robustified) squared Sampson distance of
// x2^T [t]x R x1 with analytic Jacobians and Levenberg-Marquardt. The linear
// 8-point minimises an algebraic error over 8 degrees of freedom and then
// projects; this removes most of that bias (for example 0.4 -> 0.05 degrees
// on 3000 correspondences of two facing cameras with 2 px noise).
// mask / weights as in the other functions. Needs >= 5 correspondences.
RelativePoseRefineSummary RefineRelativePose(const std::vector<Eigen::Vector2d>& x1,
                                             const std::vector<Eigen::Vector2d>& x2, RelativePose* pose,
                                             const RelativePoseRefineOptions& options = {},
                                             const std::vector<char>* mask = nullptr,
                                             const std::vector<double>* weights = nullptr);

// The closest rank-2 matrix to F in the Frobenius norm (its smallest singular
// value set to 0), from the closed-form eigen-decomposition of F^T F.
Eigen::Matrix3d ProjectToRank2(const Eigen::Matrix3d& F);

// Projects F (from normalised coordinates) to the essential manifold
// (singular values (s, s, 0)).
Eigen::Matrix3d ProjectToEssential(const Eigen::Matrix3d& E);

// The four (R, t) of E, |t| = 1. x2 = R x1 + t.
void DecomposeEssential(const Eigen::Matrix3d& E, Eigen::Matrix3d R[4], Eigen::Vector3d t[4]);

// Chooses among the four decompositions by cheirality on the given
// normalised correspondences (mask: only those with mask[i] != 0 when given):
// for each, the depths (d1, d2) minimising |d2 x2 - (d1 R x1 + t)| (rays
// with less than ~1e-6 rad parallax are not counted), and the solution with
// most points with d1 > 0 and d2 > 0 wins.
// Returns false when no solution has any point in front (or E is not finite).
bool RecoverPoseFromEssential(const Eigen::Matrix3d& E, const std::vector<Eigen::Vector2d>& x1,
                              const std::vector<Eigen::Vector2d>& x2, RelativePose* pose,
                              const std::vector<char>* mask = nullptr);
// Pointer form (n correspondences; mask null or n entries), allocation-free
// for the per-frame paths.
bool RecoverPoseFromEssential(const Eigen::Matrix3d& E, const Eigen::Vector2d* x1, const Eigen::Vector2d* x2, int n,
                              const char* mask, RelativePose* pose);

}  // namespace tripose
