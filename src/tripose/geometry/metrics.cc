#include "tripose/geometry/metrics.h"

#include <cmath>
#include <limits>

#include <Eigen/LU>
#include <Eigen/SVD>

#include "tripose/core/error.h"

namespace tripose {

Pose17 RootRelative(const Pose17& p) { return p.colwise() - p.col(0); }

double Mpjpe(const Pose17& pred, const Pose17& gt) {
  return (RootRelative(pred) - RootRelative(gt)).colwise().norm().mean();
}

double NMpjpe(const Pose17& pred, const Pose17& gt) {
  const Pose17 p = RootRelative(pred), g = RootRelative(gt);
  // loss.py n_mpjpe: scale = mean_j <p_j, g_j> / mean_j <p_j, p_j>.
  const double pp = p.squaredNorm();
  const double scale = pp > 0 ? p.cwiseProduct(g).sum() / pp : 0.0;
  return (scale * p - g).colwise().norm().mean();
}

namespace {

// loss.py p_mpjpe, in column form: H = sum_j b_j a_j^T = U S V^T (centred),
// R = U V^T; when det(V U^T) < 0 flip the last column of V and the sign of
// the last singular value. scale = trace(S') / |A0|^2. Fixed-size for Pose17
// (no allocation), dynamic for the public 3xN form.
template <typename M>
void SimilarityImpl(const M& a, const M& b, double* s, Eigen::Matrix3d* R, Eigen::Vector3d* t) {
  const Eigen::Vector3d mu_a = a.rowwise().mean(), mu_b = b.rowwise().mean();
  const M A0 = a.colwise() - mu_a, B0 = b.colwise() - mu_b;
  const double norm_a2 = A0.squaredNorm();
  if (!(norm_a2 > 0)) {  // all of a in one point: no rotation or scale to fit
    *s = 0.0;
    R->setIdentity();
    *t = mu_b;
    return;
  }
  const Eigen::Matrix3d H = B0 * A0.transpose();
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(H, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d V = svd.matrixV();
  Eigen::Vector3d sv = svd.singularValues();
  if ((V * svd.matrixU().transpose()).determinant() < 0) {
    V.col(2) = -V.col(2);
    sv(2) = -sv(2);
  }
  *R = svd.matrixU() * V.transpose();
  *s = sv.sum() / norm_a2;
  *t = mu_b - *s * (*R) * mu_a;
}

}  // namespace

void SimilarityProcrustes(const Eigen::Matrix3Xd& a, const Eigen::Matrix3Xd& b, double* s, Eigen::Matrix3d* R,
                          Eigen::Vector3d* t) {
  TRIPOSE_CHECK(a.cols() == b.cols() && a.cols() > 0,
                "SimilarityProcrustes: expected two non-empty 3xN sets of the same size, got "
                    << a.cols() << " and " << b.cols() << " points");
  SimilarityImpl(a, b, s, R, t);
}

double PMpjpe(const Pose17& pred, const Pose17& gt) {
  const Pose17 p = RootRelative(pred), g = RootRelative(gt);
  double s;
  Eigen::Matrix3d R;
  Eigen::Vector3d t;
  SimilarityImpl(p, g, &s, &R, &t);
  const Pose17 aligned = ((s * R) * p).colwise() + t;
  return (aligned - g).colwise().norm().mean();
}

namespace {
bool FramePose(const JointArray& a, int64_t f, Pose17* out) {
  const float* d = a.at(f, 0);
  for (int j = 0; j < kNumJoints; ++j)
    for (int c = 0; c < 3; ++c) {
      const float v = d[j * 3 + c];
      if (!std::isfinite(v)) return false;
      (*out)(c, j) = static_cast<double>(v);
    }
  return true;
}
}  // namespace

PoseErrorSummary ScorePoses(const JointArray& pred, const JointArray& gt) {
  TRIPOSE_CHECK(pred.joints == kNumJoints && pred.channels == 3 && gt.joints == kNumJoints && gt.channels == 3,
                "ScorePoses: expected (F," << kNumJoints << ",3) poses, got (" << pred.frames << "," << pred.joints
                                           << "," << pred.channels << ") and (" << gt.frames << "," << gt.joints << ","
                                           << gt.channels << ")");
  TRIPOSE_CHECK(pred.frames == gt.frames,
                "ScorePoses: prediction has " << pred.frames << " frames, ground truth " << gt.frames);
  TRIPOSE_CHECK(static_cast<int64_t>(pred.data.size()) == pred.frames * kNumJoints * 3 &&
                    static_cast<int64_t>(gt.data.size()) == gt.frames * kNumJoints * 3,
                "ScorePoses: JointArray data size does not match its shape");
  PoseErrorSummary out;
  double sum_m = 0, sum_n = 0, sum_p = 0;
  Pose17 p, g;
  for (int64_t f = 0; f < pred.frames; ++f) {
    if (!FramePose(pred, f, &p) || !FramePose(gt, f, &g)) {
      ++out.frames_skipped;
      continue;
    }
    sum_m += Mpjpe(p, g);
    sum_n += NMpjpe(p, g);
    sum_p += PMpjpe(p, g);
    ++out.frames;
  }
  if (out.frames == 0) {
    const double nan = std::numeric_limits<double>::quiet_NaN();
    out.mpjpe_mm = out.n_mpjpe_mm = out.p_mpjpe_mm = nan;
    return out;
  }
  const double k = 1000.0 / static_cast<double>(out.frames);  // metres -> mm, mean over frames
  out.mpjpe_mm = sum_m * k;
  out.n_mpjpe_mm = sum_n * k;
  out.p_mpjpe_mm = sum_p * k;
  return out;
}

}  // namespace tripose
