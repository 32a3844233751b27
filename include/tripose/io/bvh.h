// Biovision BVH motion files: parser and forward kinematics.
//
// HIERARCHY: a tree of ROOT / JOINT blocks with an OFFSET (the joint's
// position in its parent's frame at zero rotation, in file units) and
// CHANNELS (any subset and order of X/Y/Zposition and X/Y/Zrotation, in
// degrees). "End Site" blocks become joints named "<parent>.end" without
// channels. MOTION: "Frames: F", "Frame Time: dt" (seconds) and F x C numbers.
//
// Forward kinematics, for a joint j with parent p:
//   R_j = R_p * R_c1 * R_c2 * R_c3        (rotation channels in file order;
//                                         "Zrotation Yrotation Xrotation" gives
//                                         Rz * Ry * Rx, so X acts first)
//   p_j = p_p + R_p * (offset_j + translation channels of j)
// The root has p_p = 0, R_p = I. Some exporters (the Bandai Namco motion
// dataset) give every joint position channels that hold its whole local
// translation: the channels replace the offset instead of adding to it.
// ParseBvh detects them (BvhMotion::translation_replaces_offset): of the
// non-root joints with position channels and a non-zero OFFSET, at least 80%
// (and one) have frame-0 channels equal to the offset to 1e-3 of its length. Files
// with position channels on the root only (CMU, iClone) add, as before. Positions are in file units and in the
// file's own frame (usually Y up); io/motion.h converts to metres, Z up.
//
// Every parse error throws tripose::Error("<file>:<line>: <what>").
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace tripose {

enum class BvhChannel { kXposition, kYposition, kZposition, kXrotation, kYrotation, kZrotation };

struct BvhJoint {
  std::string name;
  int parent = -1;                                   // index into BvhMotion::joints
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();  // file units, parent frame
  std::vector<BvhChannel> channels;
  int first_channel = 0;  // index of its first value within a frame
  bool end_site = false;
};

struct BvhMotion {
  std::string source;            // the file name, for messages
  std::vector<BvhJoint> joints;  // parents come before children
  int num_channels = 0;          // values per frame
  int64_t frames = 0;
  double frame_time_s = 0;
  std::vector<double> values;  // frames * num_channels, row-major
  // Position channels are a joint's whole local translation (see above).
  bool translation_replaces_offset = false;

  double fps() const { return frame_time_s > 0 ? 1.0 / frame_time_s : 0.0; }
  int JointIndex(const std::string& name) const;  // exact match, -1 when absent
  const double* Frame(int64_t f) const { return values.data() + f * num_channels; }
};

// `name` is used in error messages (usually the path).
BvhMotion ParseBvh(const std::string& text, const std::string& name);
BvhMotion ReadBvh(const std::string& path);

// Global positions (file units) and rotations (joint frame -> file frame) of
// every joint, end sites included, at frame `f`.
void BvhForwardKinematics(const BvhMotion& motion, int64_t f, std::vector<Eigen::Vector3d>* positions,
                          std::vector<Eigen::Matrix3d>* rotations = nullptr);

// Rotation matrix of an Euler sequence applied in the given order: axes
// "ZYX" with angles (a, b, c) degrees gives Rz(a) * Ry(b) * Rx(c).
Eigen::Matrix3d EulerDegreesToMatrix(const std::string& axes, const double* angles_deg);

}  // namespace tripose
