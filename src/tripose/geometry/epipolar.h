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

#include <vector>

#include <Eigen/Core>

#include "tripose/geometry/ransac.h"

namespace tripose {

// Normalised 8-point with optional per-correspondence weights (weighted
// least squares rows). Needs >= 8 points. Returns false when degenerate.
bool EightPointFundamental(const std::vector<Eigen::Vector2d>& x1, const std::vector<Eigen::Vector2d>& x2,
                           Eigen::Matrix3d* F, const std::vector<double>* weights = nullptr);

// Sampson distance (first-order geometric error) of one correspondence, squared.
double SampsonErrorSq(const Eigen::Matrix3d& F, const Eigen::Vector2d& x1, const Eigen::Vector2d& x2);

struct FundamentalRansacResult {
  Eigen::Matrix3d F = Eigen::Matrix3d::Zero();
  RansacStats stats;
};
// 8-point in RANSAC with the Sampson distance as residual. Thresholds are in
// the coordinates of x1/x2 (normalised: the paper uses 3/(f1+f2)).
FundamentalRansacResult FundamentalRansac(const std::vector<Eigen::Vector2d>& x1,
                                          const std::vector<Eigen::Vector2d>& x2, const RansacOptions& options,
                                          const std::vector<double>* weights = nullptr);

// Projects F (from normalised coordinates) to the essential manifold
// (singular values (s, s, 0)).
Eigen::Matrix3d ProjectToEssential(const Eigen::Matrix3d& E);

// The four (R, t) of E, |t| = 1. x2 = R x1 + t.
void DecomposeEssential(const Eigen::Matrix3d& E, Eigen::Matrix3d R[4], Eigen::Vector3d t[4]);

struct RelativePose {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();  // cam2_from_cam1
  Eigen::Vector3d t = Eigen::Vector3d::Zero();      // unit norm
  int num_in_front = 0;                              // cheirality count of the chosen solution
};
// Chooses among the four decompositions by cheirality on the given
// normalised correspondences (mask: only those with mask[i] != 0 when given).
// Returns false when no solution has any point in front.
bool RecoverPoseFromEssential(const Eigen::Matrix3d& E, const std::vector<Eigen::Vector2d>& x1,
                              const std::vector<Eigen::Vector2d>& x2, RelativePose* pose,
                              const std::vector<char>* mask = nullptr);

}  // namespace tripose
