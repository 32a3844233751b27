#include "tripose/core/skeleton.h"

#include <cmath>

#include <gtest/gtest.h>

#include "tripose/core/error.h"

namespace tripose {
namespace {

TEST(Skeleton, ParentsAreTheH36mTree) {
  const std::array<int, 17> expected = {-1, 0, 1, 2, 0, 4, 5, 0, 7, 8, 9, 8, 11, 12, 8, 14, 15};
  EXPECT_EQ(H36mParents(), expected);
  for (int j = 1; j < kNumJoints; ++j) EXPECT_LT(H36mParents()[j], j);
  EXPECT_EQ(H36mBones().size(), 16u);
  EXPECT_EQ(H36mMeanBoneLengths().size(), H36mBones().size());
}

TEST(Skeleton, LeftRightPairsAreMirrorNames) {
  for (auto [l, r] : H36mLeftRightPairs()) {
    std::string ln = H36mJointNames()[l], rn = H36mJointNames()[r];
    EXPECT_EQ(ln[0], 'L');
    EXPECT_EQ(rn[0], 'R');
    EXPECT_EQ(ln.substr(1), rn.substr(1));
  }
  EXPECT_EQ(H36mJointIndex("rwrist"), kRWrist);
  EXPECT_EQ(H36mJointIndex("nope"), -1);
}

TEST(Skeleton, SideOfJointFollowsTheLeftRightPairs) {
  int left = 0, right = 0, centre = 0;
  for (int j = 0; j < kNumJoints; ++j) {
    const BodySide s = SideOfJoint(j);
    left += s == BodySide::kLeft;
    right += s == BodySide::kRight;
    centre += s == BodySide::kCentre;
  }
  EXPECT_EQ(left, 6);
  EXPECT_EQ(right, 6);
  EXPECT_EQ(centre, 5);
  EXPECT_EQ(SideOfJoint(kLWrist), BodySide::kLeft);
  EXPECT_EQ(SideOfJoint(kRFoot), BodySide::kRight);
  EXPECT_EQ(SideOfJoint(kHead), BodySide::kCentre);
  EXPECT_EQ(SideOfJoint(-1), BodySide::kCentre);
}

TEST(Skeleton, BoneLengthsForAHeightScaleTheMeansUniformly) {
  EXPECT_NEAR(H36mMeanBoneHeightM(), (0.443 + 0.446) / 0.491, 1e-12);
  const std::vector<double> b = BoneLengthsForHeight(1.60);
  ASSERT_EQ(b.size(), H36mMeanBoneLengths().size());
  for (size_t i = 0; i < b.size(); ++i)
    EXPECT_NEAR(b[i] / H36mMeanBoneLengths()[i], 1.60 / H36mMeanBoneHeightM(), 1e-12);
  // The leg of the scaled prior is 0.491 of the height.
  EXPECT_NEAR((b[1] + b[2]) / 1.60, 0.491, 1e-12);
  EXPECT_THROW(BoneLengthsForHeight(0.0), Error);
  EXPECT_THROW(BoneLengthsForHeight(170.0), Error);  // centimetres, not metres
  EXPECT_THROW(BoneLengthsForHeight(std::nan("")), Error);
}

// The names say what the joints are: ankles, and H36M's Neck/Nose joint
// (a detector's nose, a mocap skull base) never the detector's neck; the
// old names still resolve.
TEST(Skeleton, HonestJointNamesAndTheOldOnesAsAliases) {
  EXPECT_STREQ(H36mJointNames()[kRFoot], "RAnkle");
  EXPECT_STREQ(H36mJointNames()[kLFoot], "LAnkle");
  EXPECT_STREQ(H36mJointNames()[kNeck], "NeckNose");
  for (const char* n : {"Neck", "RAnkle", "RFoot", "lfoot", "NeckNose", "Neck/Nose"}) EXPECT_GE(H36mJointIndex(n), 0) << n;
  EXPECT_EQ(H36mJointIndex("RFoot"), kRFoot);
  EXPECT_EQ(H36mJointIndex("Neck"), kNeck);
  EXPECT_EQ(H36mJointIndex("Nose"), -1);
}

}  // namespace
}  // namespace tripose
