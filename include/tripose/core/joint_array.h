// JointArray: a (frames, 17, channels) float32 array in C order, the type
// every layer passes poses in. channels is 3 for 2D keypoints (x px, y px,
// confidence) and for 3D poses (x, y, z metres). A missing 2D joint is
// (NaN, NaN, 0); a missing 3D joint is (NaN, NaN, NaN).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "tripose/core/skeleton.h"

namespace tripose {

struct JointArray {
  int64_t frames = 0;
  int joints = kNumJoints;
  int channels = 3;
  std::vector<float> data;  // frames * joints * channels

  JointArray() = default;
  JointArray(int64_t f, int j = kNumJoints, int c = 3, float fill = 0.f)
      : frames(f), joints(j), channels(c), data(static_cast<size_t>(f * j * c), fill) {}

  float* at(int64_t f, int j) { return data.data() + (f * joints + j) * channels; }
  const float* at(int64_t f, int j) const { return data.data() + (f * joints + j) * channels; }
  float& operator()(int64_t f, int j, int c) { return data[(f * joints + j) * channels + c]; }
  float operator()(int64_t f, int j, int c) const { return data[(f * joints + j) * channels + c]; }
  std::vector<int64_t> shape() const { return {frames, joints, channels}; }
};

// Reads an (F,17,3) .npy (float32 or float64) and checks the shape; the
// message names the file. `channels` is the expected last dimension.
JointArray ReadJointArray(const std::string& path, int channels = 3);
// Reads an (F,J,channels) .npy with any number of joints J >= 1 (a
// detector's own keypoint layout); `joints` > 0 requires exactly that many.
JointArray ReadKeypointArray(const std::string& path, int joints = 0, int channels = 3);
void WriteJointArray(const std::string& path, const JointArray& a);

// The same poses on a shifted timeline: out frame f is `in` at the instant
// f + shift (frames, fractional: linear interpolation between the two frames
// around it), NaN where that instant is outside [0, frames - 1]. With the
// rig convention of Camera::time_offset_frames (a camera's frame f + o shows
// rig frame f), ShiftFrames(rig_poses, -o) gives what that camera's frames
// show.
JointArray ShiftFrames(const JointArray& in, double shift);

}  // namespace tripose
