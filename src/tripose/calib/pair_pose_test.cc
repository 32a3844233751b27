// Unit tests of the default method's pair stage: pooling the correspondences
// of every camera pair and the pooled relative pose of one pair.
#include "tripose/calib/pair_pose.h"

#include <gtest/gtest.h>

#include <cstdio>

#include <Eigen/Geometry>

#include "tripose/calib/observations.h"
#include "tripose/calib/synthetic_scene.h"
#include "tripose/core/error.h"
#include "tripose/geometry/rotation.h"

namespace tripose {
namespace {

// cam_b_from_cam_a of the true rig.
Eigen::Matrix3d TrueRelativeR(const SyntheticScene& s, int a, int b) {
  return s.cameras[b].cam_from_world_R * s.cameras[a].cam_from_world_R.transpose();
}

Eigen::Vector3d TrueRelativeTDirection(const SyntheticScene& s, int a, int b) {
  const Eigen::Vector3d t = s.cameras[b].cam_from_world_t - TrueRelativeR(s, a, b) * s.cameras[a].cam_from_world_t;
  return t.normalized();
}

TEST(PoolCorrespondences, OnePairPerCameraPairWithTheLowerConfidence) {
  NormalizedSequence seq;
  seq.name = "hand";
  seq.frames = 3;
  seq.num_cameras = 3;
  seq.obs.assign(3 * kNumJoints * 3, NormalizedObs());
  for (int64_t f = 0; f < 3; ++f)
    for (int j = 0; j < kNumJoints; ++j)
      for (int c = 0; c < 3; ++c) seq.at(f, j, c) = {0.01 * j + c, 0.02 * f - c, 0.9};
  seq.at(1, 4, 2).w = 0.2;  // below min_confidence 0.3: not pooled with camera 2
  seq.at(2, 5, 0).w = 0.0;  // missing in camera 0
  seq.at(0, 6, 1).w = 0.5;  // the pair's weight is the lower confidence
  PoolingOptions po;
  const std::vector<PairCorrespondences> pairs = PoolCorrespondences({seq}, po);
  ASSERT_EQ(pairs.size(), 3u);
  EXPECT_EQ(pairs[0].cam_a, 0);
  EXPECT_EQ(pairs[0].cam_b, 1);
  EXPECT_EQ(pairs[1].cam_b, 2);
  EXPECT_EQ(pairs[2].cam_a, 1);
  EXPECT_EQ(pairs[0].xa.size(), 3u * kNumJoints - 1);  // (2,5) is missing in camera 0
  EXPECT_EQ(pairs[1].xa.size(), 3u * kNumJoints - 2);  // (2,5) and (1,4)
  EXPECT_EQ(pairs[2].xa.size(), 3u * kNumJoints - 1);  // (1,4)
  // Track ids are frame * 17 + joint; coordinates and weights are the observations'.
  for (size_t i = 0; i < pairs[0].xa.size(); ++i) {
    const int64_t f = pairs[0].point_id[i] / kNumJoints;
    const int j = static_cast<int>(pairs[0].point_id[i] % kNumJoints);
    EXPECT_DOUBLE_EQ(pairs[0].xa[i].x(), seq.at(f, j, 0).x);
    EXPECT_DOUBLE_EQ(pairs[0].xb[i].y(), seq.at(f, j, 1).y);
    EXPECT_DOUBLE_EQ(pairs[0].weight[i], std::min(seq.at(f, j, 0).w, seq.at(f, j, 1).w));
  }
  // A subset of frames.
  const std::vector<std::vector<int64_t>> only_frame_2 = {{2}};
  EXPECT_EQ(PoolCorrespondences({seq}, po, &only_frame_2)[2].xa.size(), static_cast<size_t>(kNumJoints));
  // A second sequence continues the track ids.
  const std::vector<PairCorrespondences> two = PoolCorrespondences({seq, seq}, po);
  EXPECT_EQ(two[0].point_id.back(), (3 + 2) * kNumJoints + kNumJoints - 1);
  // One pair alone (the calibration pools, uses and frees one pair per
  // task) is that pair's entry, also with a subset of frames, two
  // sequences, and the pairs pooled on 2 threads.
  auto same = [](const PairCorrespondences& x, const PairCorrespondences& y) {
    return x.cam_a == y.cam_a && x.cam_b == y.cam_b && x.xa == y.xa && x.xb == y.xb && x.weight == y.weight &&
           x.point_id == y.point_id;
  };
  const std::vector<std::vector<int64_t>> frames_2_0 = {{2, 0}, {}};
  const std::vector<PairCorrespondences> sub = PoolCorrespondences({seq, seq}, po, &frames_2_0, 2);
  for (int k = 0; k < 3; ++k) {
    const int a = pairs[k].cam_a, b = pairs[k].cam_b;
    EXPECT_TRUE(same(PoolPairCorrespondences({seq}, po, nullptr, a, b), pairs[k])) << k;
    EXPECT_TRUE(same(PoolPairCorrespondences({seq, seq}, po, nullptr, a, b), two[k])) << k;
    EXPECT_TRUE(same(PoolPairCorrespondences({seq, seq}, po, &frames_2_0, a, b), sub[k])) << k;
  }
  EXPECT_FALSE(same(sub[0], two[0]));  // the subset is not everything
  // Frame 2 before frame 0, as listed; then all of the second sequence.
  EXPECT_EQ(sub[0].point_id.front(), 2 * kNumJoints);
  EXPECT_EQ(sub[0].point_id.back(), (3 + 2) * kNumJoints + kNumJoints - 1);
  EXPECT_THROW(PoolPairCorrespondences({seq}, po, nullptr, 1, 1), Error);
  EXPECT_THROW(PoolPairCorrespondences({seq}, po, nullptr, 0, 3), Error);
}

TEST(EstimatePairPose, RecoversTheTruePairFromANoisyScene) {
  SyntheticSceneOptions so;
  so.frames = 150;
  so.noise_px = 1.0;
  so.outlier_fraction = 0.02;
  const SyntheticScene scene = MakeSyntheticScene(so);
  const std::vector<NormalizedSequence> norm = NormalizeSequences(scene.cameras, {scene.sequence});
  const std::vector<PairCorrespondences> pairs = PoolCorrespondences(norm, PoolingOptions());
  for (const PairCorrespondences& p : pairs) {
    const double f = 0.5 * (scene.cameras[p.cam_a].MeanFocal() + scene.cameras[p.cam_b].MeanFocal());
    const PairPoseResult r = EstimatePairPose(p, f, PairPoseOptions());
    ASSERT_TRUE(r.valid) << p.cam_a << "-" << p.cam_b << ": " << r.failure;
    const double r_err = RotationErrorDeg(r.pose.R, TrueRelativeR(scene, p.cam_a, p.cam_b));
    std::printf("pair %d-%d: rotation error %.3f deg, sigma %.2f px, %lld/%lld inliers\n", p.cam_a, p.cam_b, r_err,
                r.noise_sigma_px, static_cast<long long>(r.num_inliers), static_cast<long long>(r.num_correspondences));
    // Before the bundle adjustment: the pooled pair alone (the rig after BA is
    // within 0.1 deg; pipeline/calibrate).
    EXPECT_LT(r_err, 0.5) << r.BriefReport();
    const double t_err =
        std::acos(std::clamp(r.pose.t.dot(TrueRelativeTDirection(scene, p.cam_a, p.cam_b)), -1.0, 1.0));
    EXPECT_LT(t_err * 180 / M_PI, 1.0) << r.BriefReport();
    EXPECT_NEAR(r.pose.t.norm(), 1.0, 1e-9);
    // 2% outliers: at least 85% of the correspondences are inliers.
    EXPECT_GT(r.num_inliers, 0.85 * r.num_correspondences) << r.BriefReport();
    EXPECT_LT(r.noise_sigma_px, 4.0) << r.BriefReport();
  }
}

TEST(EstimatePairPose, RefusesTooFewAndDegenerateCorrespondences) {
  SyntheticSceneOptions so;
  so.frames = 60;
  const SyntheticScene scene = MakeSyntheticScene(so);
  const std::vector<NormalizedSequence> norm = NormalizeSequences(scene.cameras, {scene.sequence});
  PairCorrespondences p = PoolCorrespondences(norm, PoolingOptions())[0];
  const double f = scene.cameras[0].MeanFocal();
  // Too few.
  PairCorrespondences few = p;
  few.xa.resize(20);
  few.xb.resize(20);
  few.weight.resize(20);
  few.point_id.resize(20);
  PairPoseResult r = EstimatePairPose(few, f, PairPoseOptions());
  EXPECT_FALSE(r.valid);
  EXPECT_NE(r.failure.find("only 20 keypoints seen by both cameras"), std::string::npos) << r.failure;
  // No baseline: camera b is camera a turned by 20 degrees about its centre,
  // so one homography maps every point.
  const Eigen::Matrix3d R(Eigen::AngleAxisd(20 * M_PI / 180, Eigen::Vector3d::UnitY()));
  PairCorrespondences rot = p;
  for (size_t i = 0; i < rot.xa.size(); ++i) rot.xb[i] = (R * rot.xa[i].homogeneous()).hnormalized();
  r = EstimatePairPose(rot, f, PairPoseOptions());
  EXPECT_FALSE(r.valid);
  EXPECT_NE(r.failure.find("share a centre"), std::string::npos) << r.failure;
}

}  // namespace
}  // namespace tripose
