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

}  // namespace
}  // namespace tripose
