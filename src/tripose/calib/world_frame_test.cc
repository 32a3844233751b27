// Unit tests of the gravity-aligned world: a person built in a known Z-up
// world, seen in a tilted "camera 0" frame, and the vertical, floor, heading
// and camera transform recovered from the poses alone.
#include "tripose/calib/world_frame.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include <Eigen/Geometry>

#include "tripose/core/error.h"
#include "tripose/core/skeleton.h"

namespace tripose {
namespace {

double Deg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b)) * 180.0 / M_PI;
}

// A standing person in a Z-up world with the floor at 0: legs 0.43 + 0.44 m,
// so the ankle height the estimator assumes is 0.12 * 0.87 m.
constexpr double kLeg = 0.87;
const double kAnkle = 0.12 * kLeg;

std::array<Eigen::Vector3d, kNumJoints> StandingPose() {
  std::array<Eigen::Vector3d, kNumJoints> p;
  const double a = kAnkle;
  p[kHip] = {0, 0, a + kLeg};
  p[kRHip] = {0, -0.1, a + kLeg};
  p[kRKnee] = {0, -0.1, a + 0.44};
  p[kRFoot] = {0, -0.1, a};
  p[kLHip] = {0, 0.1, a + kLeg};
  p[kLKnee] = {0, 0.1, a + 0.44};
  p[kLFoot] = {0, 0.1, a};
  p[kSpine] = {0, 0, a + kLeg + 0.25};
  p[kThorax] = {0, 0, a + kLeg + 0.5};
  p[kNeck] = {0.08, 0, a + kLeg + 0.6};
  p[kHead] = {0, 0, a + kLeg + 0.75};
  p[kLShoulder] = {0, 0.18, a + kLeg + 0.48};
  p[kLElbow] = {0, 0.2, a + kLeg + 0.2};
  p[kLWrist] = {0, 0.2, a + kLeg - 0.05};
  p[kRShoulder] = {0, -0.18, a + kLeg + 0.48};
  p[kRElbow] = {0, -0.2, a + kLeg + 0.2};
  p[kRWrist] = {0, -0.2, a + kLeg - 0.05};
  return p;
}

// The rig frame ("camera 0") of the test: rig = Q * world + c.
struct Scene {
  Eigen::Matrix3d Q = (Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 0.3, -0.2).normalized()) *
                       Eigen::AngleAxisd(2.0, Eigen::Vector3d::UnitZ()))
                          .toRotationMatrix();
  Eigen::Vector3d c{0.4, 1.3, 3.1};
  Eigen::Vector3d ToRig(const Eigen::Vector3d& w) const { return Q * w + c; }
  Eigen::Vector3d UpInRig() const { return Q * Eigen::Vector3d::UnitZ(); }
};

WorldPoses Seq(const std::string& name, JointArray poses) {
  WorldPoses w;
  w.name = name;
  w.pose3d = std::move(poses);
  return w;
}

void Put(JointArray* a, int64_t f, int j, const Eigen::Vector3d& p) {
  for (int k = 0; k < 3; ++k) (*a)(f, j, k) = static_cast<float>(p[k]);
}

// A camera looking at the person from 4 m, 1.6 m high, in the world; its
// pose in the rig frame.
Camera RigCamera(const Scene& s) {
  const Eigen::Vector3d centre_w(-4, 0.5, 1.6), target_w(0, 0, 1);
  const Eigen::Vector3d zc = (target_w - centre_w).normalized();
  const Eigen::Vector3d xc = zc.cross(Eigen::Vector3d::UnitZ()).normalized();  // right
  const Eigen::Vector3d yc = zc.cross(xc);                                       // down
  Eigen::Matrix3d cam_from_w;
  cam_from_w.row(0) = xc.transpose();
  cam_from_w.row(1) = yc.transpose();
  cam_from_w.row(2) = zc.transpose();
  Camera cam;
  cam.name = "c0";
  cam.cam_from_world_R = cam_from_w * s.Q.transpose();  // cam_from_rig
  cam.cam_from_world_t = -cam.cam_from_world_R * s.ToRig(centre_w);
  return cam;
}

TEST(WorldFrame, ParsesEveryModeAndRejectsNonsense) {
  EXPECT_EQ(ParseWorldSpec("camera0").mode, WorldFrameMode::kCamera0);
  EXPECT_EQ(ParseWorldSpec("auto").mode, WorldFrameMode::kAuto);
  EXPECT_EQ(ParseWorldSpec("motion").mode, WorldFrameMode::kMotion);
  const WorldFrameOptions s = ParseWorldSpec("static:S00_Static");
  EXPECT_EQ(s.mode, WorldFrameMode::kStatic);
  EXPECT_EQ(s.static_sequence, "S00_Static");
  const WorldFrameOptions u = ParseWorldSpec("up:0,-1,0");
  EXPECT_EQ(u.mode, WorldFrameMode::kUp);
  EXPECT_NEAR(u.up_in_rig.y(), -1, 1e-12);
  EXPECT_THROW(ParseWorldSpec("gravity"), Error);
  EXPECT_THROW(ParseWorldSpec("up:0,1"), Error);
  EXPECT_THROW(ParseWorldSpec("up:0,0,0"), Error);
  EXPECT_THROW(ParseWorldSpec("up:1,2,3x"), Error);
  EXPECT_THROW(ParseWorldSpec("static:"), Error);
}

TEST(WorldFrame, StaticTrialGivesTheVerticalFloorAndACameraTransformThatProjectsTheSame) {
  const Scene s;
  std::mt19937 rng(3);
  std::normal_distribution<double> noise(0, 0.003);
  const auto pose = StandingPose();
  // The static trial, and a second trial where the person leans 25 deg
  // forward from the ankles (a posture-based vertical would follow it).
  WorldPoses st = Seq("S00_StaticTrial", JointArray(60)), lean = Seq("S01_Balancing", JointArray(60));
  const Eigen::Matrix3d tilt = Eigen::AngleAxisd(25 * M_PI / 180, Eigen::Vector3d::UnitY()).toRotationMatrix();
  for (int64_t f = 0; f < 60; ++f)
    for (int j = 0; j < kNumJoints; ++j) {
      const Eigen::Vector3d n(noise(rng), noise(rng), noise(rng));
      Put(&st.pose3d, f, j, s.ToRig(pose[j] + n));
      const Eigen::Vector3d a = pose[kRFoot];
      Put(&lean.pose3d, f, j, s.ToRig(a + tilt * (pose[j] - a) + n));
    }
  const std::vector<Camera> rig = {RigCamera(s)};
  WorldFrameOptions o = ParseWorldSpec("auto");
  o.fps = 30;
  const WorldFrame w = EstimateWorldFrame({lean, st}, rig, o);
  ASSERT_TRUE(w.aligned);
  EXPECT_EQ(w.method, "static");
  EXPECT_NE(w.source.find("S00_StaticTrial"), std::string::npos) << w.source;
  EXPECT_EQ(w.frames_used, 60);
  // +Z of the world, seen in the rig, is the true up.
  const Eigen::Vector3d z_in_rig = w.world_from_rig_R.transpose() * Eigen::Vector3d::UnitZ();
  EXPECT_LT(Deg(z_in_rig, s.UpInRig()), 0.3);
  // The ankles of the static trial stand at the ankle height: the floor is 0.
  EXPECT_NEAR(w.ankle_height_m, kAnkle, 0.01);
  const Eigen::Vector3d ankle = w.ToWorld(s.ToRig(pose[kLFoot]));
  EXPECT_NEAR(ankle.z(), kAnkle, 0.01);
  // +X is camera 0's view direction made horizontal.
  const Eigen::Vector3d view_w = w.world_from_rig_R * rig[0].cam_from_world_R.row(2).transpose();
  EXPECT_GT(view_w.x(), 0.9);
  EXPECT_NEAR(view_w.y(), 0, 1e-9);
  EXPECT_NEAR((w.world_from_rig_R * w.world_from_rig_R.transpose() - Eigen::Matrix3d::Identity()).norm(), 0, 1e-12);
  EXPECT_NEAR(w.world_from_rig_R.determinant(), 1, 1e-12);
  // Cameras and poses moved together: every point projects as before.
  const std::vector<Camera> cw = CamerasInWorld(rig, w);
  const JointArray pw = PosesInWorld(st.pose3d, w);
  for (int j = 0; j < kNumJoints; ++j) {
    const Eigen::Vector3d p_rig(st.pose3d(5, j, 0), st.pose3d(5, j, 1), st.pose3d(5, j, 2));
    const Eigen::Vector3d p_w(pw(5, j, 0), pw(5, j, 1), pw(5, j, 2));
    EXPECT_LT((rig[0].cam_from_world_R * p_rig + rig[0].cam_from_world_t -
               (cw[0].cam_from_world_R * p_w + cw[0].cam_from_world_t))
                  .norm(),
              1e-5);
  }
  // The camera stands 1.6 m above the floor in the new world.
  EXPECT_NEAR(cw[0].CenterInWorld().z(), 1.6, 0.01);
}

TEST(WorldFrame, MotionFindsTheVerticalOfABalancingPersonWhosePostureLeans) {
  // One foot planted; the other lifted and swinging; the body over the
  // planted foot sways +-6 deg about it and the trunk leans 20 deg.
  const Scene s;
  const auto pose = StandingPose();
  WorldPoses b = Seq("balance", JointArray(300));
  const Eigen::Vector3d a = pose[kRFoot];
  for (int64_t f = 0; f < 300; ++f) {
    const double t = f / 30.0;
    const Eigen::Matrix3d sway = (Eigen::AngleAxisd(6 * M_PI / 180 * std::sin(2 * M_PI * t / 5), Eigen::Vector3d::UnitX()) *
                                  Eigen::AngleAxisd(5 * M_PI / 180 * std::cos(2 * M_PI * t / 2.5), Eigen::Vector3d::UnitY()))
                                     .toRotationMatrix();
    const Eigen::Matrix3d trunk = Eigen::AngleAxisd(20 * M_PI / 180, Eigen::Vector3d::UnitY()).toRotationMatrix();
    for (int j = 0; j < kNumJoints; ++j) {
      // The body moves over the stance (right) ankle: everything but the
      // right knee and ankle shifts 0.1 m to the right.
      Eigen::Vector3d q = pose[j];
      if (j != kRKnee && j != kRFoot) q.y() -= 0.1;
      if (j == kLKnee || j == kLFoot) q += Eigen::Vector3d(0.15 * std::sin(3 * t), 0, j == kLFoot ? 0.25 : 0.12);
      const Eigen::Vector3d pelvis = pose[kHip] - Eigen::Vector3d(0, 0.1, 0);
      if (j >= kSpine) q = pelvis + trunk * (q - pelvis);
      Put(&b.pose3d, f, j, s.ToRig(a + sway * (q - a)));
    }
  }
  WorldFrameOptions o = ParseWorldSpec("auto");  // no "static" sequence: motion
  o.fps = 30;
  const WorldFrame w = EstimateWorldFrame({b}, {RigCamera(s)}, o);
  EXPECT_EQ(w.method, "motion");
  const Eigen::Vector3d z_in_rig = w.world_from_rig_R.transpose() * Eigen::Vector3d::UnitZ();
  EXPECT_LT(Deg(z_in_rig, s.UpInRig()), 1.5);
  ASSERT_FALSE(w.warnings.empty());  // estimated from motion: said
  // The planted ankle is at the ankle height.
  EXPECT_NEAR(w.ToWorld(s.ToRig(a)).z(), kAnkle, 0.02);
}

TEST(WorldFrame, HeelAndToeKeypointsPutTheFloorUnderTheFeet) {
  // Heels and toes 2 cm above the floor (on the shoe); ankles 10.4 cm: the
  // floor is the feet's lowest points, not ankles less a ratio of the leg.
  const Scene s;
  const auto pose = StandingPose();
  WorldPoses st = Seq("static", JointArray(30));
  st.feet = JointArray(30, 4, 3);
  st.feet_side = {0, 0, 1, 1};
  const Eigen::Vector3d lift(0, 0, 0.01);  // the ankles stand 1 cm higher than StandingPose puts them
  for (int64_t f = 0; f < 30; ++f) {
    for (int j = 0; j < kNumJoints; ++j) Put(&st.pose3d, f, j, s.ToRig(pose[j] + lift));
    Put(&st.feet, f, 0, s.ToRig(Eigen::Vector3d(-0.05, -0.1, 0.02)));  // right heel
    Put(&st.feet, f, 1, s.ToRig(Eigen::Vector3d(0.15, -0.12, 0.025)));  // right big toe
    Put(&st.feet, f, 2, s.ToRig(Eigen::Vector3d(-0.05, 0.1, 0.02)));
    Put(&st.feet, f, 3, s.ToRig(Eigen::Vector3d(0.15, 0.12, 0.025)));
  }
  const WorldFrame w = EstimateWorldFrame({st}, {RigCamera(s)}, ParseWorldSpec("static"));
  ASSERT_TRUE(w.floor_from_feet);
  EXPECT_NEAR(w.ToWorld(s.ToRig(Eigen::Vector3d(-0.05, -0.1, 0.02))).z(), 0.0, 1e-3);
  EXPECT_NEAR(w.ankle_height_m, kAnkle + 0.01 - 0.02, 1e-3);  // measured: ankle above the heel
  EXPECT_EQ(w.ToJson()["floor_from"].get<std::string>().rfind("feet", 0), 0u);
}

// A "static" trial in which the person walks: its shanks may lean, and the
// estimate says so instead of passing for a measured vertical.
TEST(WorldFrame, AStaticTrialThatIsNotStillIsSaid) {
  const Scene s;
  const auto pose = StandingPose();
  WorldPoses st = Seq("S00_StaticTrial", JointArray(30));
  for (int64_t f = 0; f < 30; ++f)
    for (int j = 0; j < kNumJoints; ++j) Put(&st.pose3d, f, j, s.ToRig(pose[j] + Eigen::Vector3d(0.04 * f, 0, 0)));
  WorldFrameOptions o = ParseWorldSpec("auto");
  o.fps = 30;  // 1.2 m/s
  const WorldFrame w = EstimateWorldFrame({st}, {RigCamera(s)}, o);
  EXPECT_EQ(w.method, "static");
  bool said = false;
  for (const std::string& m : w.warnings) said = said || m.find("is not still") != std::string::npos;
  EXPECT_TRUE(said);
  // Standing still: no such warning.
  WorldPoses still = Seq("S00_StaticTrial", JointArray(30));
  for (int64_t f = 0; f < 30; ++f)
    for (int j = 0; j < kNumJoints; ++j) Put(&still.pose3d, f, j, s.ToRig(pose[j]));
  for (const std::string& m : EstimateWorldFrame({still}, {RigCamera(s)}, o).warnings)
    EXPECT_EQ(m.find("is not still"), std::string::npos) << m;
}

TEST(WorldFrame, GivenUpAndCamera0AndMissingStaticTrial) {
  const Scene s;
  const auto pose = StandingPose();
  WorldPoses p = Seq("walk", JointArray(10));
  for (int64_t f = 0; f < 10; ++f)
    for (int j = 0; j < kNumJoints; ++j) Put(&p.pose3d, f, j, s.ToRig(pose[j]));
  const std::vector<Camera> rig = {RigCamera(s)};
  WorldFrameOptions o = ParseWorldSpec("up:0,0,1");
  o.up_in_rig = s.UpInRig();
  const WorldFrame w = EstimateWorldFrame({p}, rig, o);
  EXPECT_EQ(w.method, "up");
  EXPECT_LT(Deg(w.world_from_rig_R.transpose() * Eigen::Vector3d::UnitZ(), s.UpInRig()), 1e-9);
  EXPECT_FALSE(EstimateWorldFrame({p}, rig, ParseWorldSpec("camera0")).aligned);
  EXPECT_THROW(EstimateWorldFrame({p}, rig, ParseWorldSpec("static")), Error);
  EXPECT_THROW(EstimateWorldFrame({p}, rig, ParseWorldSpec("static:nope")), Error);
  WorldPoses empty = Seq("x", JointArray(5, kNumJoints, 3, std::nanf("")));
  EXPECT_THROW(EstimateWorldFrame({empty}, rig, ParseWorldSpec("motion")), Error);
}

}  // namespace
}  // namespace tripose
