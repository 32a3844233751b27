// Pose metrics as in VideoPose3D common/loss.py, on root-relative poses
// (joint 0 subtracted), reported in millimetres by the callers (inputs in
// metres -> multiply by 1000).
//   MPJPE   = mean_j |p_j - g_j|
//   N-MPJPE = MPJPE after scaling p by s = <p, g> / <p, p> (per frame)
//   P-MPJPE = MPJPE after the optimal similarity (rotation with reflection
//             fix, scale, translation) of p onto g (per frame, Procrustes)
// Frames where either pose has a non-finite joint are skipped and counted.
// The three per-frame functions root-centre both poses themselves and return
// the input unit (metres in, metres out); ScorePoses converts to mm.
// P-MPJPE (loss.py p_mpjpe): H = sum_j g_j p_j^T = U S V^T (centred), R = U V^T;
// if det(V U^T) < 0 the last column of V and the last singular value change
// sign; scale = trace(S') / |p - mean p|^2; t = mean g - scale R mean p.
#pragma once

#include <Eigen/Core>

#include "tripose/core/joint_array.h"

namespace tripose {

using Pose17 = Eigen::Matrix<double, 3, 17>;  // columns are joints

double Mpjpe(const Pose17& pred, const Pose17& gt);
double NMpjpe(const Pose17& pred, const Pose17& gt);  // pred root-centred and scaled
double PMpjpe(const Pose17& pred, const Pose17& gt);  // after similarity Procrustes

// Similarity (s, R, t) minimising |s R a + t - b|^2 (Umeyama 1991), with the
// reflection fix. Works for 3xN.
void SimilarityProcrustes(const Eigen::Matrix3Xd& a, const Eigen::Matrix3Xd& b, double* s, Eigen::Matrix3d* R,
                          Eigen::Vector3d* t);

Pose17 RootRelative(const Pose17& p);

struct PoseErrorSummary {
  double mpjpe_mm = 0, n_mpjpe_mm = 0, p_mpjpe_mm = 0;
  int64_t frames = 0;          // frames scored
  int64_t frames_skipped = 0;  // frames with a non-finite joint in pred or gt
};
// Scores two (F,17,3) arrays in metres; root-relative inside. Means over
// the frames scored; NaN (frames = 0) when no frame could be scored. Throws
// when the shapes differ.
PoseErrorSummary ScorePoses(const JointArray& pred, const JointArray& gt);

}  // namespace tripose
