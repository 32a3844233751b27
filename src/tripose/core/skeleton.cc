#include "tripose/core/skeleton.h"

#include <cmath>

#include "tripose/core/error.h"

#include <algorithm>
#include <cctype>

namespace tripose {

const std::array<const char*, kNumJoints>& H36mJointNames() {
  static const std::array<const char*, kNumJoints> names = {
      "Hip",      "RHip", "RKnee",     "RAnkle", "LHip",   "LKnee",     "LAnkle", "Spine", "Thorax",
      "NeckNose", "Head", "LShoulder", "LElbow", "LWrist", "RShoulder", "RElbow", "RWrist"};
  return names;
}

const std::array<int, kNumJoints>& H36mParents() {
  static const std::array<int, kNumJoints> parents = {-1, 0, 1, 2, 0, 4, 5, 0, 7, 8, 9, 8, 11, 12, 8, 14, 15};
  return parents;
}

const std::vector<std::pair<int, int>>& H36mBones() {
  static const std::vector<std::pair<int, int>> bones = [] {
    std::vector<std::pair<int, int>> b;
    for (int j = 1; j < kNumJoints; ++j) b.emplace_back(H36mParents()[j], j);
    return b;
  }();
  return bones;
}

const std::vector<std::pair<int, int>>& H36mLeftRightPairs() {
  static const std::vector<std::pair<int, int>> pairs = {{kLHip, kRHip},     {kLKnee, kRKnee},
                                                         {kLFoot, kRFoot},   {kLShoulder, kRShoulder},
                                                         {kLElbow, kRElbow}, {kLWrist, kRWrist}};
  return pairs;
}

int H36mJointIndex(const std::string& name) {
  auto lower = [](std::string s) {
    std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return std::tolower(c); });
    return s;
  };
  const std::string n = lower(name);
  for (int j = 0; j < kNumJoints; ++j)
    if (lower(H36mJointNames()[j]) == n) return j;
  // The names before they were made honest (joint maps written with them
  // keep working): the ankles were "RFoot"/"LFoot", H36M's Neck/Nose "Neck".
  if (n == "rfoot") return kRFoot;
  if (n == "lfoot") return kLFoot;
  if (n == "neck" || n == "neck/nose") return kNeck;
  return -1;
}

const std::vector<double>& H36mMeanBoneLengths() {
  // Hip-RHip, RHip-RKnee, RKnee-RFoot, Hip-LHip, LHip-LKnee, LKnee-LFoot,
  // Hip-Spine, Spine-Thorax, Thorax-Neck, Neck-Head, Thorax-LShoulder,
  // LShoulder-LElbow, LElbow-LWrist, Thorax-RShoulder, RShoulder-RElbow, RElbow-RWrist.
  // Approximate means over the Human3.6M training subjects (metres).
  static const std::vector<double> lengths = {0.133, 0.443, 0.446, 0.133, 0.443, 0.446, 0.233, 0.257,
                                              0.116, 0.115, 0.150, 0.280, 0.250, 0.150, 0.280, 0.250};
  return lengths;
}

double H36mMeanBoneHeightM() {
  const std::vector<double>& b = H36mMeanBoneLengths();
  return (b[1] + b[2]) / (0.530 - 0.039);  // RHip-RKnee + RKnee-RFoot
}

std::vector<double> BoneLengthsForHeight(double height_m) {
  TRIPOSE_CHECK(std::isfinite(height_m) && height_m > 0.5 && height_m < 2.8,
                "subject height: expected a standing height in metres between 0.5 and 2.8, got " << height_m);
  std::vector<double> b = H36mMeanBoneLengths();
  const double k = height_m / H36mMeanBoneHeightM();
  for (double& x : b) x *= k;
  return b;
}

BodySide SideOfJoint(int joint) {
  for (const auto& [left, right] : H36mLeftRightPairs()) {
    if (joint == left) return BodySide::kLeft;
    if (joint == right) return BodySide::kRight;
  }
  return BodySide::kCentre;
}

}  // namespace tripose
