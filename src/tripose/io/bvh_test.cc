#include "tripose/io/bvh.h"

#include <cmath>
#include <random>
#include <string>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include "tripose/core/error.h"
#include "tripose/core/fs.h"

namespace tripose {
namespace {

const std::string kShared = TRIPOSE_SHARED_DIR;

// Two-bone chain with a non-trivial channel order on the middle joint.
const char* kSmallBvh = R"(HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
  JOINT Knee
  {
    OFFSET 0 -4 3
    CHANNELS 3 Xrotation Yrotation Zrotation
    End Site
    {
      OFFSET 1 2 2
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.02
0 0 0 0 0 0 0 0 0
10 20 30 90 0 0 30 45 60
)";

Eigen::Matrix3d Rot(const Eigen::Vector3d& axis, double deg) {
  return Eigen::AngleAxisd(deg * M_PI / 180.0, axis).toRotationMatrix();
}

TEST(Bvh, ParsesHierarchyAndMotion) {
  const BvhMotion m = ParseBvh(kSmallBvh, "small.bvh");
  ASSERT_EQ(m.joints.size(), 3u);
  EXPECT_EQ(m.joints[1].name, "Knee");
  EXPECT_EQ(m.joints[2].name, "Knee.end");
  EXPECT_TRUE(m.joints[2].end_site);
  EXPECT_EQ(m.joints[2].parent, 1);
  EXPECT_EQ(m.num_channels, 9);
  EXPECT_EQ(m.frames, 2);
  EXPECT_DOUBLE_EQ(m.fps(), 50.0);
  EXPECT_EQ(m.joints[1].first_channel, 6);
}

TEST(Bvh, ForwardKinematicsMatchesHandComputation) {
  const BvhMotion m = ParseBvh(kSmallBvh, "small.bvh");
  std::vector<Eigen::Vector3d> p;
  std::vector<Eigen::Matrix3d> r;
  // Frame 0: rest pose, positions are cumulative offsets.
  BvhForwardKinematics(m, 0, &p, &r);
  EXPECT_NEAR((p[1] - Eigen::Vector3d(0, -4, 3)).norm(), 0, 1e-12);
  EXPECT_NEAR((p[2] - Eigen::Vector3d(1, -2, 5)).norm(), 0, 1e-12);
  // Frame 1: root translated and turned 90 deg about Z; the knee's channels
  // are X Y Z in that order, so its local rotation is Rx(30) Ry(45) Rz(60).
  BvhForwardKinematics(m, 1, &p, &r);
  const Eigen::Matrix3d r_root = Rot(Eigen::Vector3d::UnitZ(), 90);
  const Eigen::Matrix3d r_knee =
      Rot(Eigen::Vector3d::UnitX(), 30) * Rot(Eigen::Vector3d::UnitY(), 45) * Rot(Eigen::Vector3d::UnitZ(), 60);
  const Eigen::Vector3d root(10, 20, 30);
  const Eigen::Vector3d knee = root + r_root * Eigen::Vector3d(0, -4, 3);
  const Eigen::Vector3d end = knee + r_root * r_knee * Eigen::Vector3d(1, 2, 2);
  EXPECT_NEAR((p[0] - root).norm(), 0, 1e-12);
  EXPECT_NEAR((p[1] - knee).norm(), 0, 1e-12);
  EXPECT_NEAR((p[2] - end).norm(), 0, 1e-12);
  EXPECT_NEAR((r[1] - r_root * r_knee).norm(), 0, 1e-12);
  // Bone lengths are the offset norms whatever the rotations.
  EXPECT_NEAR((p[2] - p[1]).norm(), 3.0, 1e-12);
  EXPECT_NEAR((p[1] - p[0]).norm(), 5.0, 1e-12);
}

// Position channels on every joint, each holding the whole local
// translation (frame 0 equals the offsets, as in the Bandai Namco files):
// the channels replace the offset. With the same channels on the root only,
// they add to it (CMU, iClone).
TEST(Bvh, PositionChannelsOnEveryJointReplaceTheOffset) {
  const char* text = R"(HIERARCHY
ROOT Root
{
  OFFSET 0 90 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT Leg
  {
    OFFSET 0 -40 0
    CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
    End Site
    {
      OFFSET 0 -5 0
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.0333333
1 92 3 0 0 0 0 -40 0 0 0 0
1 92 3 0 0 0 0 -38 0 0 0 0
)";
  const BvhMotion m = ParseBvh(text, "every_joint.bvh");
  EXPECT_TRUE(m.translation_replaces_offset);
  std::vector<Eigen::Vector3d> p;
  BvhForwardKinematics(m, 1, &p);
  EXPECT_LT((p[0] - Eigen::Vector3d(1, 92, 3)).norm(), 1e-12);   // not 1, 182, 3
  EXPECT_LT((p[1] - Eigen::Vector3d(1, 54, 3)).norm(), 1e-12);   // 92 - 38
  EXPECT_LT((p[2] - Eigen::Vector3d(1, 49, 3)).norm(), 1e-12);   // the end site's offset still adds
  // Frame 0 differing from the offsets: the channels add (a joint that is
  // moved, not placed).
  std::string moved = text;
  moved.replace(moved.find("1 92 3 0 0 0 0 -40 0"), 20, "1 92 3 0 0 0 0 -30 0");
  EXPECT_FALSE(ParseBvh(moved, "moved.bvh").translation_replaces_offset);
  // The small file (root channels only) adds.
  EXPECT_FALSE(ParseBvh(kSmallBvh, "small.bvh").translation_replaces_offset);
}

TEST(Bvh, EulerHelperComposesInListedOrder) {
  const double a[3] = {10, -20, 35};
  const Eigen::Matrix3d zyx = EulerDegreesToMatrix("ZYX", a);
  const Eigen::Matrix3d ref =
      Rot(Eigen::Vector3d::UnitZ(), 10) * Rot(Eigen::Vector3d::UnitY(), -20) * Rot(Eigen::Vector3d::UnitX(), 35);
  EXPECT_NEAR((zyx - ref).norm(), 0, 1e-12);
}

// On the real CMU files, FK keeps every joint at its OFFSET's distance from
// its parent in every frame (a rigid skeleton): checks the parser and FK.
void CheckOffsetsAreBoneLengths(const std::string& path, int* checked) {
  const BvhMotion m = ReadBvh(path);
  std::vector<Eigen::Vector3d> p;
  double worst = 0;
  for (int64_t f = 0; f < m.frames; f += 7) {
    BvhForwardKinematics(m, f, &p);
    for (size_t j = 1; j < m.joints.size(); ++j) {
      const int par = m.joints[j].parent;
      const double len = m.joints[j].offset.norm();
      worst = std::max(worst, std::abs((p[j] - p[par]).norm() - len));
      ++*checked;
    }
  }
  EXPECT_LT(worst, 1e-9) << path;
}

TEST(Bvh, CmuOffsetNormsAreJointDistances) {
  if (!PathExists(kShared + "/data/cmu/bvh")) GTEST_SKIP() << "shared data absent: " << kShared << "/data/cmu/bvh";
  int checked = 0;
  CheckOffsetsAreBoneLengths(kShared + "/data/cmu/bvh/01_01_mb.bvh", &checked);
  CheckOffsetsAreBoneLengths(kShared + "/data/cmu/bvh/131_03.bvh", &checked);
  CheckOffsetsAreBoneLengths(kShared + "/data/cmu/bvh_retargeted/002_04.bvh", &checked);
  EXPECT_GT(checked, 10000);
}

TEST(Bvh, CmuFileHeader) {
  const std::string path = kShared + "/data/cmu/bvh/01_01_mb.bvh";
  if (!PathExists(path)) GTEST_SKIP() << "shared data absent: " << path;
  const BvhMotion m = ReadBvh(path);
  EXPECT_EQ(m.frames, 2752);
  EXPECT_NEAR(m.fps(), 120.0, 0.01);
  EXPECT_EQ(m.joints.size(), 38u);
  EXPECT_EQ(m.num_channels, 6 + 30 * 3);
  // LeftUpLeg's offset is the ASF lhipjoint bone: length 2.40479 units.
  EXPECT_NEAR(m.joints[m.JointIndex("LeftUpLeg")].offset.norm(), 2.40479, 1e-4);
}

// Expects ParseBvh to throw a tripose::Error naming the file and `line`.
void ExpectBvhError(const std::string& text, int line, const std::string& fragment) {
  try {
    ParseBvh(text, "bad.bvh");
    ADD_FAILURE() << "no error for: " << fragment;
  } catch (const Error& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("bad.bvh:" + std::to_string(line) + ":"), std::string::npos) << msg;
    EXPECT_NE(msg.find(fragment), std::string::npos) << msg;
  }
}

std::string Replace(std::string s, const std::string& a, const std::string& b) {
  const size_t p = s.find(a);
  EXPECT_NE(p, std::string::npos) << a;
  if (p != std::string::npos) s.replace(p, a.size(), b);
  return s;
}

TEST(Bvh, MalformedFilesThrowWithFileAndLine) {
  const std::string ok = kSmallBvh;
  ExpectBvhError("", 1, "empty file");
  ExpectBvhError(Replace(ok, "HIERARCHY", "HIERARCH"), 1, "expected 'HIERARCHY'");
  ExpectBvhError(Replace(ok, "OFFSET 0 -4 3", "OFFSET 0 x 3"), 8, "OFFSET coordinate");
  ExpectBvhError(Replace(ok, "OFFSET 0 -4 3", "OFFSET 0 nan 3"), 8, "OFFSET coordinate");
  ExpectBvhError(Replace(ok, "Xrotation Yrotation Zrotation", "Xrotation Wrotation Zrotation"), 9,
                 "unknown channel 'Wrotation'");
  ExpectBvhError(Replace(ok, "CHANNELS 3 X", "CHANNELS 9 X"), 9, "at most 6 channels");
  ExpectBvhError(Replace(ok, "Frames: 2", "Frames: 3"), 20, "truncated MOTION data");
  ExpectBvhError(Replace(ok, "Frames: 2", "Frames: 1"), 20, "unexpected data after");
  ExpectBvhError(Replace(ok, "Frame Time: 0.02", "Frame Time: 0"), 18, "frame time must be positive");
  ExpectBvhError(Replace(ok, "Frames: 2", "Frames: -2"), 17, "frame count");
  ExpectBvhError(Replace(ok, "10 20 30", "10 2o 30"), 20, "channel value");
  // A missing '}' makes MOTION appear inside the root joint.
  ExpectBvhError(Replace(ok, "  }\n}\nMOTION", "  }\nMOTION"), 15, "expected JOINT, End Site or '}'");
}

// Issue 11: an absurd frame time (1e-300 s gave a 1-frame or an endless
// resampled output) and channel values whose forward kinematics overflow to
// infinity are errors naming the file and line.
TEST(BvhIntegrity, AbsurdFrameTimesAndHugeChannelValuesAreErrors) {
  const std::string ok = kSmallBvh;
  ExpectBvhError(Replace(ok, "Frame Time: 0.02", "Frame Time: 1e-300"), 18, "frame time must be positive and between");
  ExpectBvhError(Replace(ok, "Frame Time: 0.02", "Frame Time: 1e300"), 18, "frame time must be positive and between");
  ExpectBvhError(Replace(ok, "Frame Time: 0.02", "Frame Time: inf"), 18, "the frame time in seconds (a finite number)");
  ExpectBvhError(Replace(ok, "Frame Time: 0.02", "Frame Time: -0.02"), 18, "frame time must be positive");
  ExpectBvhError(Replace(ok, "10 20 30 90", "1e300 20 30 90"), 20, "channel value 1e+300 of frame 1 is beyond 1e+09");
  ExpectBvhError(Replace(ok, "10 20 30 90", "10 -1e200 30 90"), 20, "is beyond 1e+09");
  ExpectBvhError(Replace(ok, "OFFSET 0 -4 3", "OFFSET 0 -4 1e300"), 9, "OFFSET coordinate is beyond 1e9");
  EXPECT_NO_THROW(ParseBvh(Replace(ok, "Frame Time: 0.02", "Frame Time: 0.0083333"), "ok.bvh"));
}

// Cutting the real file anywhere gives an Error naming it, never a crash.
TEST(Bvh, TruncatedRealFileThrows) {
  const std::string path = kShared + "/data/cmu/bvh/131_03.bvh";
  if (!PathExists(path)) GTEST_SKIP() << "shared data absent: " << path;
  const std::string text = ReadFile(path);
  std::mt19937 rng(7);
  std::uniform_int_distribution<size_t> cut(1, text.size() - 200);
  int thrown = 0;
  std::vector<size_t> cuts = {10, 300, 2000, 5000};
  for (int i = 0; i < 12; ++i) cuts.push_back(cut(rng));
  for (size_t c : cuts) {
    try {
      ParseBvh(text.substr(0, c), "cut.bvh");
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("cut.bvh:"), std::string::npos) << e.what();
      ++thrown;
    }
  }
  EXPECT_EQ(thrown, static_cast<int>(cuts.size()));
}

}  // namespace
}  // namespace tripose
