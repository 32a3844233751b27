#include "tripose/io/motion.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>

#include <Eigen/Dense>
#include <gtest/gtest.h>

#include "tripose/core/error.h"
#include "tripose/core/fs.h"
#include "tripose/core/json.h"
#include "tripose/core/npy.h"
#include "tripose/core/skeleton.h"
#include "tripose/io/export.h"
#include "tripose/io/export_testing.h"

namespace tripose {
namespace {

const std::string kShared = TRIPOSE_SHARED_DIR;
const std::string kCmu = kShared + "/data/cmu";

std::string TempDir(const std::string& name) {
  const std::string d = (std::filesystem::temp_directory_path() / ("tripose_motion_test_" + name)).string();
  std::filesystem::remove_all(d);
  MakeDirs(d);
  return d;
}

Eigen::Vector3d P(const JointArray& a, int64_t f, int j) { return {a(f, j, 0), a(f, j, 1), a(f, j, 2)}; }

double Quantile(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  return v[static_cast<size_t>(q * (v.size() - 1))];
}

// Bones between directly mapped joints are rigid in the source skeleton
// (length standard deviation below max_sd metres over the frames; the
// derived pelvis and spine and the thorax, whose bones span several source
// joints, are left out), and thighs and shanks are 0.3-0.6 m.
void ExpectRigidHumanBones(const JointArray& a, double max_sd, const std::string& what) {
  for (auto [p, ch] : H36mBones()) {
    if (p == kHip || ch == kSpine || p == kSpine || p == kThorax) continue;
    double s = 0, s2 = 0;
    for (int64_t f = 0; f < a.frames; ++f) {
      const double l = (P(a, f, p) - P(a, f, ch)).norm();
      s += l;
      s2 += l * l;
    }
    const double mean = s / a.frames, sd = std::sqrt(std::max(0.0, s2 / a.frames - mean * mean));
    EXPECT_LT(sd, max_sd) << what << " bone " << H36mJointNames()[p] << "-" << H36mJointNames()[ch];
    if (ch == kRKnee || ch == kLKnee || ch == kRFoot || ch == kLFoot) {
      EXPECT_GT(mean, 0.3) << what;
      EXPECT_LT(mean, 0.6) << what;
    }
  }
}

// The acceptance check: the ASF/AMC and the BVH of CMU take 01_01 are the
// same motion, so their legs must agree. Compared: the six leg joints (hip
// centres, knees, ankles) relative to the pelvis (mid-hips), in metres in
// the world frame, in every one of the 2751 frames. The BVH has an added
// T-pose frame 0, so BVH frame f+1 is AMC frame f (skip_frames = 1); both
// are in CMU units (0.056444 m).
TEST(Motion, Cmu0101AsfAmcAndBvhAgreeOnTheLegs) {
  const std::string amc = kCmu + "/asf_amc/01_01.amc", bvh = kCmu + "/bvh/01_01_mb.bvh";
  if (!PathExists(amc) || !PathExists(bvh)) GTEST_SKIP() << "shared data absent: " << kCmu;
  const MotionClip a = LoadMotion(amc);
  MotionLoadOptions o;
  o.skip_frames = 1;
  const MotionClip b = LoadMotion(bvh, o);
  ASSERT_EQ(a.poses3d_world.frames, 2751);
  ASSERT_EQ(b.poses3d_world.frames, 2751);
  EXPECT_EQ(a.fps, 120.0);
  EXPECT_EQ(b.fps, 120.0);
  double worst = 0, worst_root = 0;
  const int legs[6] = {kRHip, kRKnee, kRFoot, kLHip, kLKnee, kLFoot};
  for (int64_t f = 0; f < a.poses3d_world.frames; ++f) {
    const Eigen::Vector3d pa = P(a.poses3d_world, f, kHip), pb = P(b.poses3d_world, f, kHip);
    worst_root = std::max(worst_root, (pa - pb).norm());
    for (int j : legs)
      worst = std::max(worst, ((P(a.poses3d_world, f, j) - pa) - (P(b.poses3d_world, f, j) - pb)).norm());
  }
  std::printf("01_01 ASF/AMC vs BVH: legs relative to pelvis max %.4f mm, pelvis %.4f mm\n", worst * 1e3,
              worst_root * 1e3);
  EXPECT_LT(worst, 1e-3);
  EXPECT_LT(worst_root, 1e-3);
  // Without the T-pose skip the frames are misaligned by one: the check fails.
  const MotionClip c = LoadMotion(bvh);
  double misaligned = 0;
  for (int64_t f = 1; f < 500; ++f)
    for (int j : legs)
      misaligned = std::max(misaligned, ((P(a.poses3d_world, f, j) - P(a.poses3d_world, f, kHip)) -
                                         (P(c.poses3d_world, f, j) - P(c.poses3d_world, f, kHip)))
                                            .norm());
  EXPECT_GT(misaligned, 1e-3);
}

struct ClipCase {
  const char* file;
  int skip;
};

// Every shared file loads to a plausible human: stature 1.4-2.0 m
// (95th percentile of head-over-lower-ankle plus 0.08 m of ankle height),
// feet near the floor (5th percentile of the lower ankle's height 0-0.2 m),
// rigid bones constant (std < 0.1 mm), thigh and shank 0.3-0.6 m.
TEST(Motion, SharedFilesArePlausibleHumans) {
  const ClipCase cases[] = {{"asf_amc/01_01.amc", 0},
                            {"asf_amc/09_12.amc", 0},
                            {"bvh/01_01_mb.bvh", 1},
                            {"bvh/131_01.bvh", 0},
                            {"bvh/131_02.bvh", 0},
                            {"bvh/131_03.bvh", 0},
                            {"bvh_retargeted/001_08.bvh", 0},
                            {"bvh_retargeted/002_01.bvh", 0},
                            {"bvh_retargeted/002_03.bvh", 0},
                            {"bvh_retargeted/002_04.bvh", 0},
                            {"bvh_retargeted/005_02.bvh", 0}};
  if (!PathExists(kCmu)) GTEST_SKIP() << "shared data absent: " << kCmu;
  for (const ClipCase& c : cases) {
    MotionLoadOptions o;
    o.skip_frames = c.skip;
    const MotionClip clip = LoadMotion(kCmu + "/" + c.file, o);
    const JointArray& a = clip.poses3d_world;
    ASSERT_GT(a.frames, 50) << c.file;
    std::vector<double> stature, foot;
    for (int64_t f = 0; f < a.frames; ++f) {
      const double low = std::min(a(f, kLFoot, 2), a(f, kRFoot, 2));
      foot.push_back(low);
      stature.push_back(a(f, kHead, 2) - low + 0.08);
    }
    const double h = Quantile(stature, 0.95), floor = Quantile(foot, 0.05);
    std::printf("%-28s frames %5lld fps %5.1f stature %.3f m, ankle p05 %.3f m\n", c.file,
                static_cast<long long>(a.frames), clip.fps, h, floor);
    EXPECT_GT(h, 1.4) << c.file;
    EXPECT_LT(h, 2.0) << c.file;
    EXPECT_GT(floor, 0.0) << c.file;
    EXPECT_LT(floor, 0.2) << c.file;
    ExpectRigidHumanBones(a, 1e-4, c.file);
  }
}

// The Bandai Namco takes (their own joint names, centimetres, 30 fps): a
// plausible adult, rigid mapped bones, and left/right the right way round:
// a forward walk moves the pelvis along forward = (LHip - RHip) x up, a
// backward walk against it (a mirrored map would flip both).
TEST(Motion, BandaiTakesArePlausibleAndFaceWhereTheyWalk) {
  const std::string dir = kShared + "/data/bandai1";
  if (!PathExists(dir)) GTEST_SKIP() << "shared data absent: " << dir;
  struct Take {
    const char* file;
    int direction;  // +1 walks forward, -1 backward, 0 not checked
  };
  const Take takes[] = {{"dataset-1_walk_normal_001.bvh", 1},
                        {"dataset-1_run_normal_001.bvh", 1},
                        {"dataset-1_walk-back_normal_001.bvh", -1},
                        {"dataset-1_bow_normal_001.bvh", 0},
                        {"dataset-1_kick_normal_001.bvh", 0}};
  for (const Take& t : takes) {
    const std::string path = dir + "/" + t.file;
    if (!PathExists(path)) GTEST_SKIP() << "shared data absent: " << path;
    const MotionClip clip = LoadMotion(path);
    const JointArray& a = clip.poses3d_world;
    ASSERT_GE(a.frames, 20) << t.file;  // the run takes are 24 frames
    EXPECT_EQ(clip.fps, 30) << t.file;
    EXPECT_NE(clip.source.find("bandai-namco"), std::string::npos) << clip.source;
    std::vector<double> stature, foot;
    for (int64_t f = 0; f < a.frames; ++f) {
      const double low = std::min(a(f, kLFoot, 2), a(f, kRFoot, 2));
      foot.push_back(low);
      stature.push_back(a(f, kHead, 2) - low + 0.08);
      EXPECT_GT(a(f, kHead, 2), a(f, kHip, 2)) << t.file << " frame " << f;
    }
    const double h = Quantile(stature, 0.95), floor = Quantile(foot, 0.05);
    std::printf("%-40s frames %4lld stature %.3f m, ankle p05 %.3f m\n", t.file, static_cast<long long>(a.frames), h,
                floor);
    EXPECT_GT(h, 1.4) << t.file;
    EXPECT_LT(h, 2.0) << t.file;
    EXPECT_GT(floor, -0.05) << t.file;
    EXPECT_LT(floor, 0.2) << t.file;
    ExpectRigidHumanBones(a, 1e-3, t.file);
    if (t.direction == 0) continue;
    int along = 0, counted = 0;
    for (int64_t f = 0; f + 3 < a.frames; f += 3) {
      const Eigen::Vector3d fwd = (P(a, f, kLHip) - P(a, f, kRHip)).cross(Eigen::Vector3d::UnitZ());
      const Eigen::Vector3d v = P(a, f + 3, kHip) - P(a, f, kHip);
      if (v.head<2>().norm() < 0.03) continue;  // standing
      ++counted;
      along += v.dot(fwd) * t.direction > 0 ? 1 : 0;
    }
    ASSERT_GT(counted, 3) << t.file << ": the take should move";
    EXPECT_GT(along, 0.8 * counted) << t.file << ": " << along << " of " << counted << " steps along the facing";
  }
}

TEST(Motion, BvhSkipAndMaxFrames) {
  const std::string bvh = kCmu + "/bvh/131_03.bvh";
  if (!PathExists(bvh)) GTEST_SKIP() << "shared data absent: " << bvh;
  const MotionClip all = LoadMotion(bvh);
  MotionLoadOptions o;
  o.skip_frames = 10;
  o.max_frames = 100;
  const MotionClip part = LoadMotion(bvh, o);
  ASSERT_EQ(part.poses3d_world.frames, 100);
  EXPECT_EQ(part.name, "131_03");
  for (int j = 0; j < kNumJoints; ++j)
    EXPECT_EQ((P(part.poses3d_world, 5, j) - P(all.poses3d_world, 15, j)).norm(), 0.0);
  o.skip_frames = 5000;
  EXPECT_THROW(LoadMotion(bvh, o), Error);
}

// World Z up: the head is above the pelvis, which is above the ankles, and
// the frame is right-handed (left is +90 deg from forward about +Z).
TEST(Motion, WorldIsZUpAndRightHanded) {
  const Eigen::Matrix3d r = WorldFromSource('Y');
  EXPECT_NEAR(r.determinant(), 1.0, 1e-15);
  EXPECT_NEAR((r * Eigen::Vector3d::UnitY() - Eigen::Vector3d::UnitZ()).norm(), 0, 1e-15);
  const std::string amc = kCmu + "/asf_amc/09_12.amc";
  if (!PathExists(amc)) GTEST_SKIP() << "shared data absent: " << amc;
  const MotionClip c = LoadMotion(amc);
  const JointArray& a = c.poses3d_world;
  int facing_ok = 0;
  for (int64_t f = 0; f < a.frames; f += 10) {
    EXPECT_GT(a(f, kHead, 2), a(f, kHip, 2) + 0.4);
    EXPECT_GT(a(f, kHip, 2), a(f, kLFoot, 2) + 0.5);
    // The body's forward (from the toes' side) is left x up for a right-handed
    // frame: forward = (LHip - RHip) x (up); the head/nose side should not
    // matter, so check with the feet: CMU walkers face where they walk.
    const Eigen::Vector3d left = P(a, f, kLHip) - P(a, f, kRHip);
    const Eigen::Vector3d fwd = left.cross(Eigen::Vector3d::UnitZ());
    // In 09_12 the subject walks forward first: pelvis velocity along forward.
    if (f + 10 < 300) {
      const Eigen::Vector3d v = P(a, f + 10, kHip) - P(a, f, kHip);
      if (v.head<2>().norm() > 0.02) facing_ok += v.dot(fwd) > 0 ? 1 : -1;
    }
  }
  EXPECT_GT(facing_ok, 0) << "the walker should face where it walks (right-handed left/right)";
}

TEST(Motion, NpyInputRoundTrips) {
  const std::string dir = TempDir("npy");
  JointArray a(20, kNumJoints, 3);
  for (size_t i = 0; i < a.data.size(); ++i) a.data[i] = static_cast<float>(std::sin(0.37 * i));
  WriteJointArray(dir + "/clip.npy", a);
  MotionLoadOptions o;
  o.npy_fps = 25;
  const MotionClip c = LoadMotion(dir + "/clip.npy", o);
  EXPECT_EQ(c.name, "clip");
  EXPECT_EQ(c.fps, 25.0);
  EXPECT_EQ(c.poses3d_world.data, a.data);
  a.data[100] = std::nanf("");
  WriteJointArray(dir + "/bad.npy", a);
  EXPECT_THROW(LoadMotion(dir + "/bad.npy"), Error);
  WriteNpyF32(dir + "/wrong.npy", {20, 16, 3}, std::vector<float>(20 * 16 * 3, 0.f));
  EXPECT_THROW(LoadMotion(dir + "/wrong.npy"), Error);
}

// A user map equal to the built-in MotionBuilder map gives identical poses;
// a map with a mean and an offset moves the joint by the expected amount.
TEST(Motion, UserJointMap) {
  const std::string bvh = kCmu + "/bvh/01_01_mb.bvh";
  if (!PathExists(bvh)) GTEST_SKIP() << "shared data absent: " << bvh;
  const std::string dir = TempDir("map");
  Json m;
  m["format"] = "tripose-joint-map";
  m["units_m"] = 0.0254 / 0.45;
  m["up"] = "Y";
  m["joints"] = {{"RHip", "RightUpLeg"},    {"RKnee", "RightLeg"},      {"RFoot", "RightFoot"},
                 {"LHip", "LeftUpLeg"},     {"LKnee", "LeftLeg"},       {"LFoot", "LeftFoot"},
                 {"Thorax", "Neck"},        {"Neck", "Head"},           {"Head", "Head.end"},
                 {"LShoulder", "LeftArm"},  {"LElbow", "LeftForeArm"},  {"LWrist", "LeftHand"},
                 {"RShoulder", "RightArm"}, {"RElbow", "RightForeArm"}, {"RWrist", "RightHand"}};
  WriteJsonFile(dir + "/same.json", m);
  MotionLoadOptions o;
  o.max_frames = 50;
  const MotionClip builtin = LoadMotion(bvh, o);
  o.joint_map_path = dir + "/same.json";
  const MotionClip user = LoadMotion(bvh, o);
  EXPECT_EQ(builtin.poses3d_world.data, user.poses3d_world.data);
  // Head = mean of Head and its end site, shifted 1 unit along the Head
  // joint's local +Y: 0.5 * (Head + Head.end) + R_head * (0, 1, 0) units.
  m["joints"]["Head"] = Json::array({Json{{"joint", "Head"}, {"offset", {0, 2, 0}}}, "Head.end"});
  m["joints"]["Spine"] = Json{{"h36m", {"Hip", "Thorax"}}};
  WriteJsonFile(dir + "/mean.json", m);
  o.joint_map_path = dir + "/mean.json";
  const MotionClip mean = LoadMotion(bvh, o);
  const double unit = 0.0254 / 0.45;
  for (int64_t f = 0; f < 50; f += 10) {
    const Eigen::Vector3d neck = P(builtin.poses3d_world, f, kNeck), top = P(builtin.poses3d_world, f, kHead);
    const Eigen::Vector3d got = P(mean.poses3d_world, f, kHead);
    // The offset has length 1 unit after the mean.
    EXPECT_NEAR((got - 0.5 * (neck + top)).norm(), unit, 1e-5);
  }
  // Bad maps: missing joint, unknown H36M name, unknown source joint.
  Json bad = m;
  bad["joints"].erase("LWrist");
  WriteJsonFile(dir + "/missing.json", bad);
  o.joint_map_path = dir + "/missing.json";
  try {
    LoadMotion(bvh, o);
    ADD_FAILURE();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("'LWrist' is not mapped"), std::string::npos) << e.what();
  }
  bad = m;
  bad["joints"]["Nose"] = "Head";
  WriteJsonFile(dir + "/unknown.json", bad);
  o.joint_map_path = dir + "/unknown.json";
  EXPECT_THROW(LoadMotion(bvh, o), Error);
  bad = m;
  bad["joints"]["LWrist"] = "LeftPaw";
  WriteJsonFile(dir + "/paw.json", bad);
  o.joint_map_path = dir + "/paw.json";
  try {
    LoadMotion(bvh, o);
    ADD_FAILURE();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("'LeftPaw'"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("01_01_mb.bvh"), std::string::npos) << e.what();
  }
  bad = m;
  bad["joints"]["Spine"] = Json{{"h36m", {"Thorax"}}};
  bad["joints"]["Thorax"] = Json{{"h36m", {"Spine"}}};
  WriteJsonFile(dir + "/cycle.json", bad);
  o.joint_map_path = dir + "/cycle.json";
  EXPECT_THROW(LoadMotion(bvh, o), Error);
}

// tripose's own BVH export reads back (as --unpaired-motion, synth
// --motion): H36M joint names, Y up, in metres, centimetres or millimetres.
TEST(Motion, OwnBvhExportReadsBackInEveryUnit) {
  const std::string dir = TempDir("own_bvh");
  const JointArray poses = MakeExportTestMotion(60, 25);
  for (double units : {1.0, 100.0, 1000.0}) {
    SCOPED_TRACE(units);
    BvhExportOptions o;
    o.fps = 25;
    o.units_per_metre = units;
    const std::string path = dir + "/own_" + std::to_string(static_cast<int>(units)) + ".bvh";
    WriteFileAtomic(path, PosesToBvh(poses, o).text);
    const MotionClip clip = LoadMotion(path);
    EXPECT_NEAR(clip.fps, 25.0, 1e-9);
    ASSERT_EQ(clip.poses3d_world.frames, poses.frames);
    double worst = 0;
    for (int64_t f = 0; f < poses.frames; ++f)
      for (int j = 0; j < kNumJoints; ++j)
        for (int k = 0; k < 3; ++k) worst = std::max<double>(worst, std::abs(clip.poses3d_world(f, j, k) - poses(f, j, k)));
    EXPECT_LT(worst, 1e-3) << clip.source;
    EXPECT_NE(clip.source.find("tripose-h36m"), std::string::npos) << clip.source;
  }
  // A unit the thigh length cannot tell (decimetres) is an error, not a guess.
  BvhExportOptions o;
  o.units_per_metre = 10;
  WriteFileAtomic(dir + "/dm.bvh", PosesToBvh(poses, o).text);
  try {
    LoadMotion(dir + "/dm.bvh");
    ADD_FAILURE();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("fits none of metres, centimetres or millimetres"), std::string::npos)
        << e.what();
    EXPECT_NE(std::string(e.what()).find("dm.bvh"), std::string::npos) << e.what();
  }
}

TEST(Motion, BadInputsNameTheFile) {
  const std::string dir = TempDir("bad");
  WriteFileAtomic(dir + "/x.c3d", "junk");
  try {
    LoadMotion(dir + "/x.c3d");
    ADD_FAILURE();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("x.c3d"), std::string::npos);
  }
  // An AMC with no ASF beside it.
  WriteFileAtomic(dir + "/07_01.amc", ":FULLY-SPECIFIED\n1\nroot 0 0 0 0 0 0\n");
  try {
    LoadMotion(dir + "/07_01.amc");
    ADD_FAILURE();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("--asf"), std::string::npos) << e.what();
  }
  // A BVH with unknown joint names.
  WriteFileAtomic(dir + "/robot.bvh",
                  "HIERARCHY\nROOT Base\n{\nOFFSET 0 0 0\nCHANNELS 3 Xposition Yposition Zposition\n"
                  "End Site\n{\nOFFSET 0 1 0\n}\n}\nMOTION\nFrames: 1\nFrame Time: 0.1\n0 0 0\n");
  try {
    LoadMotion(dir + "/robot.bvh");
    ADD_FAILURE();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("robot.bvh: unknown BVH skeleton"), std::string::npos) << e.what();
  }
  MotionLoadOptions o;
  o.skip_frames = -1;
  EXPECT_THROW(o.Check(), Error);
}

}  // namespace
}  // namespace tripose
