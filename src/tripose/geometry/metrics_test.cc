#include "tripose/geometry/metrics.h"

#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "tripose/core/error.h"
#include "tripose/geometry/rotation.h"
#include "tripose/geometry/test_scene.h"

namespace tripose {
namespace {

// A plausible standing pose in metres (H36M order), pelvis at (0.5, 2, 0.95).
Pose17 StandingPose() {
  const double j[17][3] = {{0, 0, 0.95},        {-0.13, 0, 0.93},   {-0.14, 0.02, 0.5},  {-0.15, 0.03, 0.07},
                           {0.13, 0, 0.93},     {0.14, -0.01, 0.5}, {0.16, 0.0, 0.07},   {0.0, 0.02, 1.18},
                           {0.0, 0.03, 1.43},   {0.0, 0.0, 1.52},   {0.01, -0.02, 1.65}, {0.17, 0.03, 1.40},
                           {0.32, 0.08, 1.18},  {0.40, 0.05, 0.95}, {-0.17, 0.03, 1.40}, {-0.29, -0.1, 1.2},
                           {-0.31, -0.25, 1.05}};
  Pose17 p;
  for (int k = 0; k < 17; ++k) p.col(k) = Eigen::Vector3d(j[k][0] + 0.5, j[k][1] + 2.0, j[k][2]);
  return p;
}

JointArray ToArray(const std::vector<Pose17>& poses) {
  JointArray a(static_cast<int64_t>(poses.size()));
  for (size_t f = 0; f < poses.size(); ++f)
    for (int j = 0; j < 17; ++j)
      for (int c = 0; c < 3; ++c) a(f, j, c) = static_cast<float>(poses[f](c, j));
  return a;
}

double SumSq(const Pose17& pred, const Pose17& gt, double s, const Eigen::Matrix3d& R, const Eigen::Vector3d& t) {
  return ((((s * R) * pred).colwise() + t) - gt).squaredNorm();
}

TEST(Metrics, MpjpeHandWorked) {
  const Pose17 gt = StandingPose();
  // Every joint but the root moves by (3, 4, 0) mm: root-relative, 16 joints
  // are 5 mm off and the root 0 mm, so MPJPE = 16 * 5 / 17 mm.
  Pose17 pred = gt;
  for (int j = 1; j < 17; ++j) pred.col(j) += Eigen::Vector3d(0.003, 0.004, 0);
  EXPECT_NEAR(Mpjpe(pred, gt), 16.0 * 0.005 / 17.0, 1e-15);
  const PoseErrorSummary s = ScorePoses(ToArray({pred}), ToArray({gt}));
  EXPECT_NEAR(s.mpjpe_mm, 16.0 * 5.0 / 17.0, 2e-4);  // float32 storage
  EXPECT_EQ(s.frames, 1);
  // Moving only the root: root-relative, all 16 others move by -(3, 4, 0).
  Pose17 root_moved = gt;
  root_moved.col(0) += Eigen::Vector3d(0.003, 0.004, 0);
  EXPECT_NEAR(Mpjpe(root_moved, gt), 16.0 * 0.005 / 17.0, 1e-15);
  // A global translation cancels.
  EXPECT_NEAR(Mpjpe((gt.colwise() + Eigen::Vector3d(1, 2, 3)).eval(), gt), 0.0, 1e-15);
  // One joint 17 mm off along z: 1 mm.
  Pose17 one = gt;
  one(2, kLWrist) += 0.017;
  EXPECT_NEAR(Mpjpe(one, gt), 0.001, 1e-15);
}

TEST(Metrics, PMpjpeIsZeroForASimilarityTransform) {
  std::mt19937_64 rng(1);
  const Pose17 gt = StandingPose();
  for (int k = 0; k < 20; ++k) {
    const Eigen::Matrix3d R = testing_scene::RandomRotation(&rng);
    const double s = 0.3 + 0.2 * k;
    const Pose17 pred = ((s * R) * gt).colwise() + Eigen::Vector3d(k, -2.0 * k, 0.5);
    EXPECT_LT(PMpjpe(pred, gt) * 1000, 1e-9) << k;
    EXPECT_GT(Mpjpe(pred, gt), 1e-3);
    double s_est;
    Eigen::Matrix3d R_est;
    Eigen::Vector3d t_est;
    SimilarityProcrustes(pred, gt, &s_est, &R_est, &t_est);
    EXPECT_NEAR(s_est, 1.0 / s, 1e-12);
    EXPECT_LT(RotationErrorDeg(R_est, R.transpose()), 1e-9);
  }
  const PoseErrorSummary sum =
      ScorePoses(ToArray({((0.7 * testing_scene::RandomRotation(&rng)) * gt).eval()}), ToArray({gt}));
  EXPECT_LT(sum.p_mpjpe_mm, 1e-3);  // float32 round-off only
}

TEST(Metrics, NMpjpeIsZeroForAScaledPose) {
  const Pose17 gt = StandingPose();
  for (double s : {0.5, 0.9, 1.3, 4.0}) {
    const Pose17 pred = (s * gt).colwise() + Eigen::Vector3d(0.3, 0.1, -2);
    EXPECT_LT(NMpjpe(pred, gt) * 1000, 1e-9) << s;
    EXPECT_GT(Mpjpe(pred, gt), 1e-3);
  }
  // Not invariant to rotation (unlike P-MPJPE).
  const Eigen::Matrix3d R = AngleAxisToRotation({0, 0, 0.3});
  EXPECT_GT(NMpjpe((R * gt).eval(), gt), 0.01);
  // The optimal scale: no other scale does better.
  Pose17 noisy = 1.1 * gt;
  noisy(0, 5) += 0.05;
  noisy(2, 12) -= 0.04;
  const Pose17 p = RootRelative(noisy), g = RootRelative(gt);
  const double scale = p.cwiseProduct(g).sum() / p.squaredNorm();
  EXPECT_NEAR(NMpjpe(noisy, gt), (scale * p - g).colwise().norm().mean(), 1e-15);
}

TEST(Metrics, ProcrustesReflectionFix) {
  // Non-planar pose mirrored (x -> -x): the best proper similarity cannot
  // undo a reflection, so P-MPJPE stays clearly positive, R is proper, and
  // the least-squares fit is a local optimum among proper similarities.
  const Pose17 gt = RootRelative(StandingPose());
  Pose17 mirrored = gt;
  mirrored.row(0) *= -1;
  double s;
  Eigen::Matrix3d R;
  Eigen::Vector3d t;
  SimilarityProcrustes(mirrored, gt, &s, &R, &t);
  EXPECT_NEAR(R.determinant(), 1.0, 1e-12);
  EXPECT_GT(PMpjpe(mirrored, gt), 0.01);
  std::mt19937_64 rng(2);
  std::normal_distribution<double> n(0, 1e-3);
  const double best = SumSq(mirrored, gt, s, R, t);
  for (int k = 0; k < 200; ++k) {
    const Eigen::Matrix3d Rp = R * AngleAxisToRotation({n(rng), n(rng), n(rng)});
    EXPECT_LE(best, SumSq(mirrored, gt, s * (1 + n(rng)), Rp, t + Eigen::Vector3d(n(rng), n(rng), n(rng))));
  }
  // A planar pose (all z = 0) mirrored in x is a 180-degree turn about y:
  // the fix must find it (H has rank 2 and det(V U^T) < 0 before the fix).
  Pose17 planar = gt;
  planar.row(2).setZero();
  Pose17 planar_mirrored = planar;
  planar_mirrored.row(0) *= -1;
  EXPECT_LT(PMpjpe(planar_mirrored, planar), 1e-12);
  SimilarityProcrustes(planar_mirrored, planar, &s, &R, &t);
  EXPECT_NEAR(R.determinant(), 1.0, 1e-12);
  EXPECT_NEAR(s, 1.0, 1e-12);
}

TEST(Metrics, ScorePosesSkipsNonFiniteFrames) {
  const Pose17 gt = StandingPose();
  Pose17 off = gt;
  off(2, kHead) += 0.017;  // 1 mm MPJPE
  Pose17 bad = gt;
  bad(1, 4) = std::nan("");
  const JointArray pred = ToArray({off, bad, gt});
  const JointArray truth = ToArray({gt, gt, gt});
  const PoseErrorSummary s = ScorePoses(pred, truth);
  EXPECT_EQ(s.frames, 2);
  EXPECT_EQ(s.frames_skipped, 1);
  EXPECT_NEAR(s.mpjpe_mm, 0.5, 1e-4);  // mean of 1 mm and 0 mm
  // The other two are the means of the per-frame values (frame 3 is exact).
  EXPECT_NEAR(s.p_mpjpe_mm, 1000 * PMpjpe(off, gt) / 2, 1e-4);
  EXPECT_NEAR(s.n_mpjpe_mm, 1000 * NMpjpe(off, gt) / 2, 1e-4);
  EXPECT_GT(s.p_mpjpe_mm, 0.1);
  // Nothing scorable: NaN, not a fake 0.
  const PoseErrorSummary none = ScorePoses(ToArray({bad}), ToArray({gt}));
  EXPECT_EQ(none.frames, 0);
  EXPECT_TRUE(std::isnan(none.mpjpe_mm) && std::isnan(none.p_mpjpe_mm));
  // Shapes must match.
  EXPECT_THROW(ScorePoses(ToArray({gt, gt}), ToArray({gt})), Error);
}

TEST(Metrics, DegeneratePredictionIsFinite) {
  const Pose17 gt = StandingPose();
  const Pose17 collapsed = Pose17::Zero();  // every joint at one point
  EXPECT_TRUE(std::isfinite(PMpjpe(collapsed, gt)));
  EXPECT_TRUE(std::isfinite(NMpjpe(collapsed, gt)));
  // s = 0: every joint maps to the gt centroid, the error is the mean spread.
  const Pose17 g = RootRelative(gt);
  const double spread = (g.colwise() - g.rowwise().mean()).colwise().norm().mean();
  EXPECT_NEAR(PMpjpe(collapsed, gt), spread, 1e-12);
}

}  // namespace
}  // namespace tripose
