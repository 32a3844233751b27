#include "tripose/io/keypoint_formats.h"

#include <cmath>
#include <map>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "tripose/core/error.h"

namespace tripose {
namespace {

// The detector layouts, written out a second time as plain numbers (from
// OpenPose's poseParameters, the openpose_train BODY_25B README, Pose2Sim's
// skeletons.py and the HALPE definition), so the name tables are checked
// against independent facts.
struct DirectIndices {
  int rhip, rknee, rankle, lhip, lknee, lankle, nose, lsh, lel, lwr, rsh, rel, rwr;
};
const DirectIndices kCocoLike = {12, 14, 16, 11, 13, 15, 0, 5, 7, 9, 6, 8, 10};
const DirectIndices kBody25 = {9, 10, 11, 12, 13, 14, 0, 5, 6, 7, 2, 3, 4};

// Keypoint i at (100 + i, 1000 + 2 i) with confidence 0.30 + 0.01 i.
std::vector<float> Ramp(KeypointFormat f) {
  std::vector<float> kp;
  for (int i = 0; i < KeypointCount(f); ++i) {
    kp.push_back(100.f + i);
    kp.push_back(1000.f + 2.f * i);
    kp.push_back(0.30f + 0.01f * i);
  }
  return kp;
}

void ExpectJoint(const std::vector<float>& out, int joint, double x, double y, double c, const char* what) {
  SCOPED_TRACE(what);
  EXPECT_NEAR(out[3 * joint], x, 1e-3) << H36mJointNames()[joint];
  EXPECT_NEAR(out[3 * joint + 1], y, 1e-3) << H36mJointNames()[joint];
  EXPECT_NEAR(out[3 * joint + 2], c, 1e-6) << H36mJointNames()[joint];
}

void ExpectDirectFrom(const std::vector<float>& kp, const std::vector<float>& out, int joint, int index) {
  ExpectJoint(out, joint, kp[3 * index], kp[3 * index + 1], kp[3 * index + 2], "direct");
}

void ExpectMissing(const std::vector<float>& out, int joint) {
  EXPECT_TRUE(std::isnan(out[3 * joint])) << H36mJointNames()[joint];
  EXPECT_TRUE(std::isnan(out[3 * joint + 1])) << H36mJointNames()[joint];
  EXPECT_EQ(out[3 * joint + 2], 0.f) << H36mJointNames()[joint];
}

TEST(KeypointFormats, CountsAndIndependentIndexFacts) {
  EXPECT_EQ(KeypointCount(KeypointFormat::kCoco17), 17);
  EXPECT_EQ(KeypointCount(KeypointFormat::kBody25), 25);
  EXPECT_EQ(KeypointCount(KeypointFormat::kBody25B), 25);
  EXPECT_EQ(KeypointCount(KeypointFormat::kHalpe26), 26);
  const std::map<std::string, int> body25 = {{"Neck", 1},  {"MidHip", 8}, {"RKnee", 10}, {"LAnkle", 14},
                                             {"REye", 15}, {"LEar", 18},  {"LHeel", 21}, {"RHeel", 24}};
  for (const auto& [n, i] : body25) EXPECT_EQ(KeypointIndex(KeypointFormat::kBody25, n), i) << n;
  const std::map<std::string, int> body25b = {{"LEye", 1},       {"RShoulder", 6}, {"LWrist", 9},   {"RAnkle", 16},
                                              {"UpperNeck", 17}, {"HeadTop", 18},  {"LBigToe", 19}, {"RHeel", 24}};
  for (const auto& [n, i] : body25b) EXPECT_EQ(KeypointIndex(KeypointFormat::kBody25B, n), i) << n;
  const std::map<std::string, int> halpe = {{"Head", 17},    {"Neck", 18},      {"Hip", 19},   {"LBigToe", 20},
                                            {"RBigToe", 21}, {"RSmallToe", 23}, {"LHeel", 24}, {"RHeel", 25}};
  for (const auto& [n, i] : halpe) EXPECT_EQ(KeypointIndex(KeypointFormat::kHalpe26, n), i) << n;
  EXPECT_EQ(KeypointIndex(KeypointFormat::kCoco17, "RAnkle"), 16);
  EXPECT_EQ(KeypointIndex(KeypointFormat::kCoco17, "Neck"), -1);
  EXPECT_EQ(KeypointIndex(KeypointFormat::kBody25B, "Neck"), -1);  // UpperNeck is not the thorax
}

TEST(KeypointFormats, NamesParse) {
  EXPECT_EQ(KeypointFormatFromName("BODY_25B"), KeypointFormat::kBody25B);
  EXPECT_EQ(KeypointFormatFromName("body25"), KeypointFormat::kBody25);
  EXPECT_EQ(KeypointFormatFromName("COCO"), KeypointFormat::kCoco17);
  EXPECT_EQ(KeypointFormatFromName("halpe_26"), KeypointFormat::kHalpe26);
  for (KeypointFormat f :
       {KeypointFormat::kCoco17, KeypointFormat::kBody25, KeypointFormat::kBody25B, KeypointFormat::kHalpe26})
    EXPECT_EQ(KeypointFormatFromName(KeypointFormatName(f)), f);
  EXPECT_THROW(KeypointFormatFromName("body_135", "x.json"), Error);
}

TEST(KeypointFormats, EvaluationOrderCoversEveryJointOnceAndPrecedesUses) {
  std::vector<int> position(kNumJoints, -1);
  for (int i = 0; i < kNumJoints; ++i) {
    const int j = H36mEvaluationOrder()[i];
    ASSERT_GE(j, 0);
    ASSERT_LT(j, kNumJoints);
    EXPECT_EQ(position[j], -1) << "joint twice";
    position[j] = i;
  }
  for (KeypointFormat f :
       {KeypointFormat::kCoco17, KeypointFormat::kBody25, KeypointFormat::kBody25B, KeypointFormat::kHalpe26})
    for (int j = 0; j < kNumJoints; ++j) {
      EXPECT_FALSE(H36mRules(f)[j].alternatives.empty()) << KeypointFormatName(f) << " " << j;
      for (const JointAlternative& a : H36mRules(f)[j].alternatives)
        for (const auto* set : {&a.base, &a.from, &a.to})
          for (const JointSource& s : *set) {
            if (s.h36m) {
              EXPECT_LT(position[s.index], position[j]) << KeypointFormatName(f) << " " << a.description;
            } else {
              EXPECT_LT(s.index, KeypointCount(f));
            }
          }
    }
}

void CheckDirect(KeypointFormat f, const DirectIndices& d) {
  SCOPED_TRACE(KeypointFormatName(f));
  const std::vector<float> kp = Ramp(f);
  const std::vector<float> out = MapToH36m(f, kp);
  ExpectDirectFrom(kp, out, kRHip, d.rhip);
  ExpectDirectFrom(kp, out, kRKnee, d.rknee);
  ExpectDirectFrom(kp, out, kRFoot, d.rankle);
  ExpectDirectFrom(kp, out, kLHip, d.lhip);
  ExpectDirectFrom(kp, out, kLKnee, d.lknee);
  ExpectDirectFrom(kp, out, kLFoot, d.lankle);
  ExpectDirectFrom(kp, out, kNeck, d.nose);
  ExpectDirectFrom(kp, out, kLShoulder, d.lsh);
  ExpectDirectFrom(kp, out, kLElbow, d.lel);
  ExpectDirectFrom(kp, out, kLWrist, d.lwr);
  ExpectDirectFrom(kp, out, kRShoulder, d.rsh);
  ExpectDirectFrom(kp, out, kRElbow, d.rel);
  ExpectDirectFrom(kp, out, kRWrist, d.rwr);
}

TEST(KeypointFormats, DirectJointsComeFromTheRightKeypoints) {
  CheckDirect(KeypointFormat::kCoco17, kCocoLike);
  CheckDirect(KeypointFormat::kBody25B, kCocoLike);
  CheckDirect(KeypointFormat::kHalpe26, kCocoLike);
  CheckDirect(KeypointFormat::kBody25, kBody25);
}

// Value of keypoint i in Ramp().
double RX(int i) { return 100.0 + i; }
double RY(int i) { return 1000.0 + 2.0 * i; }
double RC(int i) { return 0.30f + 0.01f * i; }

TEST(KeypointFormats, DerivedJointsCoco) {
  const auto kp = Ramp(KeypointFormat::kCoco17);
  const auto out = MapToH36m(KeypointFormat::kCoco17, kp);
  // pelvis = mid(LHip 11, RHip 12), thorax = mid(LShoulder 5, RShoulder 6)
  const double px = 0.5 * (RX(11) + RX(12)), py = 0.5 * (RY(11) + RY(12)), pc = RC(11);
  const double tx = 0.5 * (RX(5) + RX(6)), ty = 0.5 * (RY(5) + RY(6)), tc = RC(5);
  ExpectJoint(out, kHip, px, py, pc, "pelvis");
  ExpectJoint(out, kThorax, tx, ty, tc, "thorax");
  ExpectJoint(out, kSpine, 0.5 * (px + tx), 0.5 * (py + ty), std::min(pc, tc), "spine");
  // Head: the three estimates; the most confident wins. Eyes: min(c1, c2,
  // pelvis, thorax) = c1 = 0.31; ears: min(c3, c4, thorax) = 0.33; nose:
  // min(c0, ...) = 0.30. So the ears estimate.
  const double ex = 0.5 * (RX(3) + RX(4)), ey = 0.5 * (RY(3) + RY(4));
  ExpectJoint(out, kHead, ex + 0.82 * (ex - tx), ey + 0.82 * (ey - ty), RC(3), "head from ears");
}

TEST(KeypointFormats, HeadEstimatePicksTheMostConfidentAndEyesFormula) {
  auto kp = Ramp(KeypointFormat::kCoco17);
  for (int i : {1, 2}) kp[3 * i + 2] = 0.9f;  // eyes very confident
  kp[3 * 3 + 2] = 0.1f;                       // one ear weak
  const auto out = MapToH36m(KeypointFormat::kCoco17, kp);
  const double px = 0.5 * (RX(11) + RX(12)), py = 0.5 * (RY(11) + RY(12));
  const double tx = 0.5 * (RX(5) + RX(6)), ty = 0.5 * (RY(5) + RY(6));
  const double ex = 0.5 * (RX(1) + RX(2)), ey = 0.5 * (RY(1) + RY(2));
  // eyes: min(0.9, 0.9, pelvis 0.41, thorax 0.35) = 0.35 beats nose 0.30 and ears 0.10
  ExpectJoint(out, kHead, ex + 0.29 * (tx - px), ey + 0.29 * (ty - py), RC(5), "head from eyes");
  // Only the nose left:
  for (int i : {1, 2, 3, 4}) kp[3 * i + 2] = 0.f;
  const auto out2 = MapToH36m(KeypointFormat::kCoco17, kp);
  ExpectJoint(out2, kHead, RX(0) + 0.36 * (tx - px), RY(0) + 0.36 * (ty - py), RC(0), "head from nose");
}

TEST(KeypointFormats, DerivedJointsBody25UseNeckAndMidHipThenFallBack) {
  auto kp = Ramp(KeypointFormat::kBody25);
  auto out = MapToH36m(KeypointFormat::kBody25, kp);
  ExpectJoint(out, kHip, RX(8), RY(8), RC(8), "pelvis = MidHip");
  ExpectJoint(out, kThorax, RX(1), RY(1), RC(1), "thorax = Neck");
  ExpectJoint(out, kSpine, 0.5 * (RX(8) + RX(1)), 0.5 * (RY(8) + RY(1)), RC(1), "spine");
  // No MidHip, no Neck: mid-hips (9, 12), mid-shoulders (2, 5).
  kp[3 * 8 + 2] = 0.f;
  kp[3 * 1 + 2] = 0.f;
  out = MapToH36m(KeypointFormat::kBody25, kp);
  ExpectJoint(out, kHip, 0.5 * (RX(9) + RX(12)), 0.5 * (RY(9) + RY(12)), RC(9), "pelvis = mid-hips");
  ExpectJoint(out, kThorax, 0.5 * (RX(2) + RX(5)), 0.5 * (RY(2) + RY(5)), RC(2), "thorax = mid-shoulders");
  // And without LHip (12) the pelvis is missing, hence the spine too; the
  // head falls back to the ears (REar 17, LEar 18), which need no pelvis.
  kp[3 * 12 + 2] = 0.f;
  out = MapToH36m(KeypointFormat::kBody25, kp);
  ExpectMissing(out, kHip);
  ExpectMissing(out, kSpine);
  ExpectMissing(out, kLHip);
  const double tx = 0.5 * (RX(2) + RX(5)), ty = 0.5 * (RY(2) + RY(5));
  const double ex = 0.5 * (RX(17) + RX(18)), ey = 0.5 * (RY(17) + RY(18));
  ExpectJoint(out, kHead, ex + 0.82 * (ex - tx), ey + 0.82 * (ey - ty), RC(2), "head from ears");
}

TEST(KeypointFormats, DerivedJointsBody25BAndHalpe) {
  {
    auto kp = Ramp(KeypointFormat::kBody25B);
    auto out = MapToH36m(KeypointFormat::kBody25B, kp);
    ExpectJoint(out, kHip, 0.5 * (RX(11) + RX(12)), 0.5 * (RY(11) + RY(12)), RC(11), "pelvis");
    ExpectJoint(out, kThorax, 0.5 * (RX(5) + RX(6)), 0.5 * (RY(5) + RY(6)), RC(5), "thorax, not UpperNeck");
    ExpectJoint(out, kHead, RX(18), RY(18), RC(18), "HeadTop");
    kp[3 * 18 + 2] = 0.01f;  // a weak head top still beats the estimates (tier 0)
    out = MapToH36m(KeypointFormat::kBody25B, kp);
    ExpectJoint(out, kHead, RX(18), RY(18), 0.01, "weak HeadTop");
  }
  {
    auto kp = Ramp(KeypointFormat::kHalpe26);
    auto out = MapToH36m(KeypointFormat::kHalpe26, kp);
    ExpectJoint(out, kHip, RX(19), RY(19), RC(19), "pelvis = Hip");
    ExpectJoint(out, kThorax, RX(18), RY(18), RC(18), "thorax = Neck");
    ExpectJoint(out, kHead, RX(17), RY(17), RC(17), "Head");
  }
}

TEST(KeypointFormats, MissingClampAndThreshold) {
  std::vector<float> kp(3 * 25, 0.f);
  auto out = MapToH36m(KeypointFormat::kBody25B, kp);
  for (int j = 0; j < kNumJoints; ++j) ExpectMissing(out, j);
  kp = Ramp(KeypointFormat::kBody25B);
  kp[3 * 14 + 2] = 1.7f;                                 // RKnee above 1 (AlphaPose does this)
  kp[3 * 16] = std::numeric_limits<float>::quiet_NaN();  // RAnkle x NaN
  kp[3 * 13 + 2] = 0.2f;                                 // LKnee weak
  out = MapToH36m(KeypointFormat::kBody25B, kp, 0.25f);
  EXPECT_EQ(out[3 * kRKnee + 2], 1.f);
  ExpectMissing(out, kRFoot);
  ExpectMissing(out, kLKnee);  // at or below --min-confidence
  out = MapToH36m(KeypointFormat::kBody25B, kp, 0.f);
  EXPECT_NEAR(out[3 * kLKnee + 2], 0.2, 1e-6);
  EXPECT_THROW(MapToH36m(KeypointFormat::kCoco17, std::vector<float>(50, 1.f)), Error);
}

}  // namespace
}  // namespace tripose
