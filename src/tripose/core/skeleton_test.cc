#include "tripose/core/skeleton.h"

#include <gtest/gtest.h>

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

}  // namespace
}  // namespace tripose
