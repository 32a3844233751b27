// Unit tests of the default method's rig stage: rotation averaging over the
// pair graph and the whole initial rig from pooled pairs.
#include "tripose/calib/rig_init.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include "tripose/calib/pair_pose.h"
#include "tripose/calib/synthetic_scene.h"
#include "tripose/core/error.h"
#include "tripose/geometry/rotation.h"

namespace tripose {
namespace {

Eigen::Matrix3d Rot(double deg, const Eigen::Vector3d& axis) {
  return Eigen::AngleAxisd(deg * M_PI / 180, axis.normalized()).toRotationMatrix();
}

PairPoseResult Pair(int a, int b, const std::vector<Eigen::Matrix3d>& R, int64_t inliers, double noise_deg = 0) {
  PairPoseResult p;
  p.cam_a = a;
  p.cam_b = b;
  p.valid = true;
  p.num_inliers = inliers;
  p.pose.R = Rot(noise_deg, Eigen::Vector3d(1, 2, 3)) * R[b] * R[a].transpose();
  return p;
}

TEST(AverageRotations, ExactPairsGiveTheRigWithCameraZeroAsTheWorld) {
  // cam_from_world of 4 cameras, world = camera 0.
  const std::vector<Eigen::Matrix3d> R = {Eigen::Matrix3d::Identity(), Rot(80, {0, 1, 0.1}), Rot(170, {0.1, 1, 0}),
                                          Rot(-95, {0, 1, -0.2})};
  const std::vector<PairPoseResult> pairs = {Pair(0, 1, R, 900), Pair(1, 2, R, 800), Pair(2, 3, R, 700),
                                             Pair(0, 3, R, 600), Pair(0, 2, R, 100)};
  std::vector<Eigen::Matrix3d> est;
  std::vector<int> parent;
  std::string error;
  ASSERT_TRUE(AverageRotations(4, pairs, 20, &est, &parent, &error)) << error;
  for (int c = 0; c < 4; ++c) EXPECT_LT(RotationErrorDeg(est[c], R[c]), 1e-6) << c;
  EXPECT_EQ(parent[0], -1);
  // The maximum spanning tree takes the pairs with most inliers: 0-1, 1-2, 2-3.
  EXPECT_EQ(parent[1], 0);
  EXPECT_EQ(parent[2], 1);
  EXPECT_EQ(parent[3], 2);
}

TEST(AverageRotations, AveragingSpreadsTheErrorOfOneBadPair) {
  const std::vector<Eigen::Matrix3d> R = {Eigen::Matrix3d::Identity(), Rot(90, {0, 1, 0}), Rot(180, {0, 1, 0})};
  // The tree pair 1-2 is 3 degrees off; the other two pairs are exact.
  const std::vector<PairPoseResult> pairs = {Pair(0, 1, R, 1000), Pair(1, 2, R, 900, 3.0), Pair(0, 2, R, 800)};
  std::vector<Eigen::Matrix3d> chained, averaged;
  std::vector<int> parent;
  std::string error;
  ASSERT_TRUE(AverageRotations(3, pairs, 0, &chained, &parent, &error)) << error;
  ASSERT_TRUE(AverageRotations(3, pairs, 20, &averaged, &parent, &error)) << error;
  EXPECT_NEAR(RotationErrorDeg(chained[2], R[2]), 3.0, 1e-6);  // the tree alone chains the error
  EXPECT_LT(RotationErrorDeg(averaged[2], R[2]), 2.0);         // averaging pulls it back toward the exact pair
}

TEST(AverageRotations, ACameraWithoutAValidPairIsNamed) {
  const std::vector<Eigen::Matrix3d> R = {Eigen::Matrix3d::Identity(), Rot(90, {0, 1, 0}), Rot(180, {0, 1, 0})};
  std::vector<PairPoseResult> pairs = {Pair(0, 1, R, 1000), Pair(1, 2, R, 900)};
  pairs[1].valid = false;
  std::vector<Eigen::Matrix3d> est;
  std::vector<int> parent;
  std::string error;
  EXPECT_FALSE(AverageRotations(3, pairs, 20, &est, &parent, &error));
  EXPECT_NE(error.find("2"), std::string::npos) << error;
}

TEST(InitializeRig, FromPooledPairsOfANoisyScene) {
  SyntheticSceneOptions so;
  so.frames = 150;
  so.noise_px = 1.0;
  const SyntheticScene scene = MakeSyntheticScene(so);
  const std::vector<NormalizedSequence> norm = NormalizeSequences(scene.cameras, {scene.sequence});
  std::vector<PairPoseResult> pairs;
  for (const PairCorrespondences& p : PoolCorrespondences(norm, PoolingOptions())) {
    const double f = 0.5 * (scene.cameras[p.cam_a].MeanFocal() + scene.cameras[p.cam_b].MeanFocal());
    pairs.push_back(EstimatePairPose(p, f, PairPoseOptions()));
    ASSERT_TRUE(pairs.back().valid) << pairs.back().failure;
  }
  std::vector<Camera> intrinsics = scene.cameras;
  for (Camera& c : intrinsics) {
    c.cam_from_world_R.setIdentity();
    c.cam_from_world_t.setZero();
  }
  const RigInitResult rig = InitializeRig(intrinsics, pairs, norm, {{}}, RigInitOptions());
  ASSERT_EQ(rig.cameras.size(), 4u);
  EXPECT_LT((rig.cameras[0].cam_from_world_R - Eigen::Matrix3d::Identity()).norm(), 1e-12);
  EXPECT_LT(rig.cameras[0].cam_from_world_t.norm(), 1e-12);
  ASSERT_GE(rig.gauge_camera, 1);
  EXPECT_NEAR(rig.cameras[rig.gauge_camera].cam_from_world_t.norm(), 1.0, 1e-9);  // unit baseline
  // Rotations against the truth (relative to camera 0), and the camera
  // centres up to the unknown scale: distances relative to the gauge baseline.
  const Eigen::Vector3d c0 = scene.cameras[0].CenterInWorld();
  const double base_true = (scene.cameras[rig.gauge_camera].CenterInWorld() - c0).norm();
  const double base_est = rig.cameras[rig.gauge_camera].CenterInWorld().norm();
  for (int c = 1; c < 4; ++c) {
    const Eigen::Matrix3d rel_true = scene.cameras[c].cam_from_world_R * scene.cameras[0].cam_from_world_R.transpose();
    EXPECT_LT(RotationErrorDeg(rig.cameras[c].cam_from_world_R, rel_true), 0.3) << c;
    const double d_true = (scene.cameras[c].CenterInWorld() - c0).norm() / base_true;
    const double d_est = rig.cameras[c].CenterInWorld().norm() / base_est;
    EXPECT_NEAR(d_est, d_true, 0.02 * d_true) << c;
  }
  // The triangulations on 2 and 3 threads give the same bits (the sequence
  // three times: 7,650 tracks, 2 chunks of 4096).
  std::vector<NormalizedSequence> three = {norm[0], norm[0], norm[0]};
  RigInitOptions one_thread;
  const RigInitResult r1 = InitializeRig(intrinsics, pairs, three, {{}, {}, {}}, one_thread);
  for (const int threads : {2, 3}) {
    RigInitOptions many;
    many.threads = threads;
    const RigInitResult rn = InitializeRig(intrinsics, pairs, three, {{}, {}, {}}, many);
    for (int c = 0; c < 4; ++c) {
      EXPECT_EQ(rn.cameras[c].cam_from_world_R, r1.cameras[c].cam_from_world_R) << c;
      EXPECT_EQ(rn.cameras[c].cam_from_world_t, r1.cameras[c].cam_from_world_t) << c;
    }
    EXPECT_EQ(rn.resection_median_px, r1.resection_median_px);
  }
  RigInitOptions bad;
  bad.threads = 0;
  EXPECT_THROW(bad.Check(), Error);
}

TEST(InitializeRig, ADisconnectedCameraIsAnError) {
  SyntheticSceneOptions so;
  so.frames = 60;
  const SyntheticScene scene = MakeSyntheticScene(so);
  const std::vector<NormalizedSequence> norm = NormalizeSequences(scene.cameras, {scene.sequence});
  std::vector<PairPoseResult> pairs;
  for (const PairCorrespondences& p : PoolCorrespondences(norm, PoolingOptions())) {
    PairPoseResult r = EstimatePairPose(p, scene.cameras[0].MeanFocal(), PairPoseOptions());
    if (p.cam_a == 3 || p.cam_b == 3) r.valid = false;  // camera 3 has no usable pair
    pairs.push_back(r);
  }
  EXPECT_THROW(InitializeRig(scene.cameras, pairs, norm, {{}}, RigInitOptions()), Error);
  RigInitResult out;
  std::string failure;
  EXPECT_FALSE(TryInitializeRig(scene.cameras, pairs, norm, {{}}, RigInitOptions(), &out, &failure));
  EXPECT_FALSE(failure.empty());
}

}  // namespace
}  // namespace tripose
