// The canonical skeleton: Human3.6M's 17 joints.
//
//  0 Hip (pelvis)  1 RHip  2 RKnee  3 RFoot (ankle)  4 LHip  5 LKnee  6 LFoot
//  7 Spine  8 Thorax  9 Neck/Nose  10 Head  11 LShoulder  12 LElbow  13 LWrist
//  14 RShoulder  15 RElbow  16 RWrist
// Parents: [-1,0,1,2,0,4,5,0,7,8,9,8,11,12,8,14,15]. Joint 0 is the root.
#pragma once

#include <array>
#include <string>
#include <utility>
#include <vector>

namespace tripose {

constexpr int kNumJoints = 17;

enum H36mJoint : int {
  kHip = 0,
  kRHip = 1,
  kRKnee = 2,
  kRFoot = 3,
  kLHip = 4,
  kLKnee = 5,
  kLFoot = 6,
  kSpine = 7,
  kThorax = 8,
  kNeck = 9,
  kHead = 10,
  kLShoulder = 11,
  kLElbow = 12,
  kLWrist = 13,
  kRShoulder = 14,
  kRElbow = 15,
  kRWrist = 16
};

const std::array<const char*, kNumJoints>& H36mJointNames();
const std::array<int, kNumJoints>& H36mParents();
// The 16 bones as (parent, child) pairs, in child order 1..16.
const std::vector<std::pair<int, int>>& H36mBones();
// Left/right joint pairs (left, right): hips, knees, feet, shoulders, elbows, wrists.
const std::vector<std::pair<int, int>>& H36mLeftRightPairs();
// The side of the body a joint (and the bone ending at it) is on.
enum class BodySide { kLeft, kRight, kCentre };
BodySide SideOfJoint(int joint);

// Index of a joint by name (case-insensitive); -1 when unknown.
int H36mJointIndex(const std::string& name);

// Mean bone lengths in metres of the Human3.6M training subjects, one per
// bone in H36mBones() order. Used as the default scale prior.
const std::vector<double>& H36mMeanBoneLengths();

// The standing height (floor to the top of the head) the H36M mean bones
// stand for: their hip-to-ankle leg (thigh + shank) is 0.491 of the height in
// the Drillis-Contini segment proportions (hip 0.530 H, ankle 0.039 H), so
// (0.443 + 0.446) / 0.491 = 1.81 m.
double H36mMeanBoneHeightM();
// The H36M mean bone lengths scaled to a subject of this standing height,
// metres (> 0.5 and < 2.8, checked).
std::vector<double> BoneLengthsForHeight(double height_m);

}  // namespace tripose
