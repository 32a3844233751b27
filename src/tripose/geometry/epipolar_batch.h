// Minimal 8-point samples of F solved several at a time (one per SIMD lane):
// the batch path of EpipolarEstimator<8> (geometry/epipolar_estimator.h).
// Internal to the geometry layer.
#pragma once

#include <Eigen/Core>

namespace tripose::epipolar_internal {

constexpr int kBatchLanes = 4;

// The data of one estimator: every datum's 8-point row (n x 9, row-major),
// built in the set's Hartley frame (x_set = s (x - c)); row_ok[i] = 0 for an
// unusable datum; the points themselves and the optional MSAC weights.
struct BatchData {
  const double* rows = nullptr;
  const char* row_ok = nullptr;
  const Eigen::Vector2d* x1 = nullptr;
  const Eigen::Vector2d* x2 = nullptr;
  const double* w = nullptr;  // MSAC weights (null: 1); the samples are unweighted
  int n = 0;
  double set_s1 = 1, set_s2 = 1;
  Eigen::Vector2d set_c1 = Eigen::Vector2d::Zero(), set_c2 = Eigen::Vector2d::Zero();
};

// For `count` (1..kBatchLanes) samples of 8 indices each (samples[8 l + k]):
// the model of each sample, as EpipolarEstimator<8>::GenerateModels gives
// it on its minimal path (the null vector of the sample's 8 rows, rank 2 in
// the sample's own Hartley frame, unit Frobenius norm; here the null vector
// comes from Householder reflections instead of pivoted elimination, so the
// two agree to rounding and possibly in sign), its MSAC score at th2 and its
// inlier count. ok[l] = 0: degenerate sample, no model (F, score, inliers
// undefined).
void EightPointBatch(const BatchData& data, const int* samples, int count, double th2, Eigen::Matrix3d* F,
                     double* score, int* inliers, char* ok);

}  // namespace tripose::epipolar_internal
