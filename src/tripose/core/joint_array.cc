#include "tripose/core/joint_array.h"

#include <cmath>
#include <limits>

#include "tripose/core/error.h"
#include "tripose/core/npy.h"

namespace tripose {

JointArray ReadJointArray(const std::string& path, int channels) {
  NpyArray a = ReadNpy(path);
  TRIPOSE_CHECK(a.shape.size() == 3 && a.shape[1] == kNumJoints && a.shape[2] == channels,
                path << ": expected an array of shape (F," << kNumJoints << "," << channels << "), got rank "
                     << a.shape.size()
                     << (a.shape.size() == 3 ? " (" + std::to_string(a.shape[0]) + "," + std::to_string(a.shape[1]) +
                                                   "," + std::to_string(a.shape[2]) + ")"
                                             : std::string()));
  JointArray out;
  out.frames = a.shape[0];
  out.joints = kNumJoints;
  out.channels = channels;
  out.data = a.AsFloat32();
  return out;
}

JointArray ReadKeypointArray(const std::string& path, int joints, int channels) {
  NpyArray a = ReadNpy(path);
  TRIPOSE_CHECK(a.shape.size() == 3 && a.shape[1] >= 1 && a.shape[2] == channels && (joints <= 0 || a.shape[1] == joints),
                path << ": expected an array of shape (F," << (joints > 0 ? std::to_string(joints) : std::string("J"))
                     << "," << channels << "), got rank " << a.shape.size());
  JointArray out;
  out.frames = a.shape[0];
  out.joints = static_cast<int>(a.shape[1]);
  out.channels = channels;
  out.data = a.AsFloat32();
  return out;
}

void WriteJointArray(const std::string& path, const JointArray& a) {
  TRIPOSE_CHECK(static_cast<int64_t>(a.data.size()) == a.frames * a.joints * a.channels,
                path << ": JointArray data size does not match its shape");
  WriteNpyF32(path, a.shape(), a.data);
}

JointArray ShiftFrames(const JointArray& in, double shift) {
  TRIPOSE_CHECK(std::isfinite(shift), "ShiftFrames: the shift must be finite, got " << shift);
  JointArray out(in.frames, in.joints, in.channels, std::numeric_limits<float>::quiet_NaN());
  for (int64_t f = 0; f < in.frames; ++f) {
    const double t = static_cast<double>(f) + shift;
    const double fl = std::floor(t + 1e-9);
    const double a = t - fl;
    if (fl < 0 || fl >= static_cast<double>(in.frames)) continue;
    const int64_t f0 = static_cast<int64_t>(fl);
    if (a > 1e-9 && f0 + 1 >= in.frames) continue;
    for (int j = 0; j < in.joints; ++j)
      for (int k = 0; k < in.channels; ++k)
        out(f, j, k) = static_cast<float>(a > 1e-9 ? (1 - a) * in(f0, j, k) + a * in(f0 + 1, j, k) : in(f0, j, k));
  }
  return out;
}

}  // namespace tripose
