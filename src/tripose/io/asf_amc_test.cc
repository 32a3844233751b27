#include "tripose/io/asf_amc.h"

#include <cmath>
#include <random>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include "tripose/core/error.h"
#include "tripose/core/fs.h"

namespace tripose {
namespace {

const std::string kShared = TRIPOSE_SHARED_DIR;

const char* kSmallAsf = R"(# test skeleton
:version 1.10
:name TEST
:units
  mass 1.0
  length 0.5
  angle deg
:documentation
  free text: anything
:root
   order TX TY TZ RX RY RZ
   axis XYZ
   position 0 0 0
   orientation 0 0 0
:bonedata
  begin
     id 1
     name femur
     direction 0 -1 0
     length 4
     axis 0 0 30  XYZ
    dof rx ry rz
    limits (-160.0 20.0)
           (-70.0 70.0)
           (-60.0 70.0)
  end
  begin
     id 2
     name tibia
     direction 0 -1 0
     length 3
     axis 0 0 30 XYZ
    dof rx
    limits (-10.0 170.0)
  end
:hierarchy
  begin
    root femur
    femur tibia
  end
)";

const char* kSmallAmc = R"(:FULLY-SPECIFIED
:DEGREES
1
root 1 2 3 0 0 0
femur 0 0 0
tibia 0
2
root 1 2 3 0 90 0
femur 90 0 0
tibia 45
)";

Eigen::Matrix3d Rot(const Eigen::Vector3d& axis, double deg) {
  return Eigen::AngleAxisd(deg * M_PI / 180.0, axis).toRotationMatrix();
}

TEST(AsfAmc, ParsesUnitsBonesAndHierarchy) {
  const AsfSkeleton s = ParseAsf(kSmallAsf, "t.asf");
  EXPECT_NEAR(s.metres_per_unit, 0.0254 / 0.5, 1e-15);
  ASSERT_EQ(s.bones.size(), 2u);
  EXPECT_EQ(s.bones[0].name, "femur");
  EXPECT_EQ(s.bones[1].parent, 0);
  EXPECT_EQ(s.bones[0].dofs.size(), 3u);
  ASSERT_EQ(s.bones[0].limits.size(), 3u);
  EXPECT_DOUBLE_EQ(s.bones[0].limits[2].second, 70.0);
  EXPECT_EQ(s.root_order.size(), 6u);
}

TEST(AsfAmc, ForwardKinematicsMatchesHandComputation) {
  const AsfSkeleton s = ParseAsf(kSmallAsf, "t.asf");
  const AmcMotion m = ParseAmc(kSmallAmc, "t.amc", s);
  ASSERT_EQ(m.frames, 2);
  AsfPose p;
  AsfForwardKinematics(s, m, 0, &p);
  EXPECT_NEAR((p.root - Eigen::Vector3d(1, 2, 3)).norm(), 0, 1e-12);
  EXPECT_NEAR((p.bone_end[0] - Eigen::Vector3d(1, -2, 3)).norm(), 0, 1e-12);
  EXPECT_NEAR((p.bone_end[1] - Eigen::Vector3d(1, -5, 3)).norm(), 0, 1e-12);
  // Frame 2: root turned 90 deg about Y; femur rx = 90 in its local frame C =
  // Rz(30), i.e. about the world axis C * x; tibia rx = 45 about the same axis.
  AsfForwardKinematics(s, m, 1, &p);
  const Eigen::Matrix3d c = Rot(Eigen::Vector3d::UnitZ(), 30);
  const Eigen::Matrix3d w_root = Rot(Eigen::Vector3d::UnitY(), 90);
  const Eigen::Matrix3d w_femur = w_root * c * Rot(Eigen::Vector3d::UnitX(), 90) * c.transpose();
  const Eigen::Matrix3d w_tibia = w_femur * c * Rot(Eigen::Vector3d::UnitX(), 45) * c.transpose();
  const Eigen::Vector3d knee = Eigen::Vector3d(1, 2, 3) + 4 * (w_femur * Eigen::Vector3d(0, -1, 0));
  const Eigen::Vector3d ankle = knee + 3 * (w_tibia * Eigen::Vector3d(0, -1, 0));
  EXPECT_NEAR((p.bone_end[0] - knee).norm(), 0, 1e-12);
  EXPECT_NEAR((p.bone_end[1] - ankle).norm(), 0, 1e-12);
  EXPECT_NEAR((p.bone_frame[0] - w_femur * c).norm(), 0, 1e-12);
}

// FK of the real CMU files: every bone end lies `length` (ASF units) from its
// start in every frame, and times the unit scale this is the joint distance
// in metres, e.g. lfemur 7.1578 units = 0.40403 m for subject 01.
TEST(AsfAmc, CmuBoneLengthsAreJointDistances) {
  for (const char* subject : {"01", "09"}) {
    const std::string asf = kShared + "/data/cmu/asf_amc/" + subject + ".asf";
    const std::string amc = kShared + "/data/cmu/asf_amc/" + subject + (subject[1] == '1' ? "_01.amc" : "_12.amc");
    if (!PathExists(asf) || !PathExists(amc)) GTEST_SKIP() << "shared data absent: " << asf;
    const AsfSkeleton s = ReadAsf(asf);
    EXPECT_NEAR(s.metres_per_unit, 0.056444, 1e-6);
    EXPECT_EQ(s.bones.size(), 30u);
    const AmcMotion m = ReadAmc(amc, s);
    EXPECT_GT(m.frames, 1000);
    AsfPose p;
    double worst = 0;
    for (int64_t f = 0; f < m.frames; f += 5) {
      AsfForwardKinematics(s, m, f, &p);
      for (size_t b = 0; b < s.bones.size(); ++b)
        worst = std::max(worst, std::abs((p.bone_end[b] - p.bone_start[b]).norm() - s.bones[b].length));
    }
    EXPECT_LT(worst, 1e-9) << subject;
    if (std::string(subject) == "01") {
      const int lfemur = s.BoneIndex("lfemur");
      AsfForwardKinematics(s, m, 100, &p);
      EXPECT_NEAR((p.bone_end[lfemur] - p.bone_start[lfemur]).norm() * s.metres_per_unit, 7.1578 * 0.0254 / 0.45, 1e-9);
      EXPECT_EQ(m.frames, 2751);
    }
  }
}

void ExpectAsfError(const std::string& text, int line, const std::string& fragment) {
  try {
    ParseAsf(text, "bad.asf");
    ADD_FAILURE() << "no error for: " << fragment;
  } catch (const Error& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("bad.asf:" + std::to_string(line) + ":"), std::string::npos) << msg;
    EXPECT_NE(msg.find(fragment), std::string::npos) << msg;
  }
}

void ExpectAmcError(const std::string& text, int line, const std::string& fragment) {
  const AsfSkeleton s = ParseAsf(kSmallAsf, "t.asf");
  try {
    ParseAmc(text, "bad.amc", s);
    ADD_FAILURE() << "no error for: " << fragment;
  } catch (const Error& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("bad.amc:" + std::to_string(line) + ":"), std::string::npos) << msg;
    EXPECT_NE(msg.find(fragment), std::string::npos) << msg;
  }
}

std::string Replace(std::string s, const std::string& a, const std::string& b) {
  const size_t p = s.find(a);
  EXPECT_NE(p, std::string::npos) << a;
  if (p != std::string::npos) s.replace(p, a.size(), b);
  return s;
}

TEST(AsfAmc, MalformedAsfThrowsWithFileAndLine) {
  const std::string ok = kSmallAsf;
  ExpectAsfError(Replace(ok, "length 4", "length four"), 20, "bone length");
  ExpectAsfError(Replace(ok, "length 0.5", "length -1"), 6, "must be positive");
  ExpectAsfError(Replace(ok, "angle deg", "angle grad"), 7, "'deg' or 'rad'");
  ExpectAsfError(Replace(ok, "dof rx ry rz", "dof rx qq rz"), 22, "unknown dof 'qq'");
  ExpectAsfError(Replace(ok, "(-60.0 70.0)\n", ""), 23, "3 dofs but 4 limit numbers");
  ExpectAsfError(Replace(ok, "axis 0 0 30 XYZ", "axis 0 0 30 XXZ"), 32, "axis");
  ExpectAsfError(Replace(ok, "femur tibia", "femur fibula"), 39, "unknown bone 'fibula'");
  // Found by fuzz_io_asf: an id beyond int was a float-to-int overflow (UBSan).
  ExpectAsfError(Replace(ok, "id 1\n", "id 9223372036854775807\n"), 17, "bone id must be a whole number");
  ExpectAsfError(Replace(ok, "id 1\n", "id 1.5\n"), 17, "bone id must be a whole number");
  ExpectAsfError(Replace(ok, "    femur tibia\n", ""), 27, "not connected to the root");
  // Truncated inside :bonedata and inside :hierarchy.
  ExpectAsfError(ok.substr(0, ok.find("  end\n  begin")), 16, "not closed by 'end'");
  ExpectAsfError(ok.substr(0, ok.rfind("  end")), 39, ":hierarchy is not closed");
  ExpectAsfError(ok.substr(0, ok.find(":hierarchy")), 35, "no :hierarchy");
}

TEST(AsfAmc, MalformedAmcThrowsWithFileAndLine) {
  const std::string ok = kSmallAmc;
  ExpectAmcError(Replace(ok, "femur 90 0 0", "femur 90 0"), 9, "needs 3 values, got 2");
  ExpectAmcError(Replace(ok, "femur 90 0 0", "fibula 90 0 0"), 9, "unknown bone 'fibula'");
  ExpectAmcError(Replace(ok, "tibia 45", "tibia 4x5"), 10, "dof value");
  ExpectAmcError(Replace(ok, "2\nroot", "3\nroot"), 7, "expected frame number 2");
  ExpectAmcError(Replace(ok, "tibia 0\n", ""), 6, "no values for bone 'tibia'");
  // Truncated at a line boundary inside the last frame.
  ExpectAmcError(ok.substr(0, ok.rfind("tibia 45")), 9, "no values for bone 'tibia'");
  ExpectAmcError(":FULLY-SPECIFIED\n", 1, "no frames");
  // Numbering may start at 0 (some exporters); it must stay consecutive.
  const AsfSkeleton s = ParseAsf(kSmallAsf, "t.asf");
  EXPECT_EQ(
      ParseAmc(Replace(Replace(ok, "2\nroot", "1\nroot"), "1\nroot 1 2 3 0 0 0", "0\nroot 1 2 3 0 0 0"), "t.amc", s)
          .frames,
      2);
  ExpectAmcError(Replace(ok, "1\nroot 1 2 3 0 0 0", "0\nroot 1 2 3 0 0 0"), 7, "expected frame number 1");
}

// Issue 11: dof values beyond any recording (1e300: forward kinematics
// overflows to infinity) and absurd unit multipliers are errors.
TEST(AsfAmcIntegrity, HugeValuesAndAbsurdUnitsAreErrors) {
  ExpectAmcError(Replace(kSmallAmc, "tibia 45", "tibia 1e300"), 10, "a dof value '1e300' is beyond 1e9 in magnitude");
  ExpectAmcError(Replace(kSmallAmc, "root 1 2 3 0 90 0", "root 1 2 -5e12 0 90 0"), 8, "beyond 1e9");
  const std::string asf = kSmallAsf;
  const size_t p = asf.find("length ");
  ASSERT_NE(p, std::string::npos);
  const size_t e = asf.find('\n', p);
  const std::string tiny = asf.substr(0, p) + "length 1e-300" + asf.substr(e);
  try {
    ParseAsf(tiny, "t.asf");
    ADD_FAILURE() << "accepted a length multiplier of 1e-300";
  } catch (const Error& err) {
    EXPECT_NE(std::string(err.what()).find("units length must be positive and between 1e-6 and 1e6"), std::string::npos)
        << err.what();
  }
}

TEST(AsfAmc, TruncatedRealFilesThrow) {
  const std::string asf_path = kShared + "/data/cmu/asf_amc/01.asf";
  const std::string amc_path = kShared + "/data/cmu/asf_amc/01_01.amc";
  if (!PathExists(asf_path) || !PathExists(amc_path)) GTEST_SKIP() << "shared data absent: " << asf_path;
  const std::string asf = ReadFile(asf_path);
  const AsfSkeleton s = ParseAsf(asf, asf_path);
  int thrown = 0, tried = 0;
  for (size_t cut : {size_t(5), size_t(200), size_t(1000), size_t(3000), size_t(5000), asf.size() - 40}) {
    ++tried;
    try {
      ParseAsf(asf.substr(0, cut), "cut.asf");
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("cut.asf:"), std::string::npos) << e.what();
      ++thrown;
    }
  }
  const std::string amc = ReadFile(amc_path);
  std::mt19937 rng(3);
  std::uniform_int_distribution<size_t> pick(1, amc.size() - 1);
  const size_t offsets[3] = {20, 80, 200};
  for (int i = 0; i < 12; ++i) {
    // Cut inside a frame (after its "root" line starts) so that it is incomplete.
    const size_t root = amc.find("\nroot", pick(rng));
    if (root == std::string::npos) continue;
    const size_t cut = root + 1 + offsets[i % 3];
    ++tried;
    try {
      ParseAmc(amc.substr(0, cut), "cut.amc", s);
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("cut.amc:"), std::string::npos) << e.what();
      ++thrown;
    }
  }
  EXPECT_EQ(thrown, tried);
}

}  // namespace
}  // namespace tripose
