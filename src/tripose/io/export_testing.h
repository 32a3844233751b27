// Test-only motion for the export, render and viewer tests: a rigid H36M-17
// skeleton with its own (not T-like) bone geometry, every joint rotating
// about its own axis (twist included), the root walking a circle. World Z up,
// metres. Header-only; include it from *_test.cc files only.
#pragma once

#include <array>
#include <cmath>
#include <cstdint>
#include <random>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "tripose/core/joint_array.h"
#include "tripose/core/skeleton.h"

namespace tripose {
namespace testing_motion {

// Rest offsets of each joint from its parent, in the Z-up body frame
// (x forward, y left, z up), metres.
inline const std::array<Eigen::Vector3d, kNumJoints>& RestOffsets() {
  static const std::array<Eigen::Vector3d, kNumJoints> o = {
      Eigen::Vector3d(0, 0, 0),           Eigen::Vector3d(0.02, -0.12, -0.03), Eigen::Vector3d(0.0, -0.01, -0.44),
      Eigen::Vector3d(-0.02, 0.0, -0.45), Eigen::Vector3d(0.02, 0.12, -0.03),  Eigen::Vector3d(0.0, 0.01, -0.44),
      Eigen::Vector3d(-0.02, 0.0, -0.45), Eigen::Vector3d(0.03, 0.0, 0.22),    Eigen::Vector3d(0.01, 0.0, 0.25),
      Eigen::Vector3d(0.03, 0.0, 0.11),   Eigen::Vector3d(0.0, 0.0, 0.12),     Eigen::Vector3d(-0.01, 0.15, -0.02),
      Eigen::Vector3d(0.0, 0.02, -0.28),  Eigen::Vector3d(0.02, 0.0, -0.25),   Eigen::Vector3d(-0.01, -0.15, -0.02),
      Eigen::Vector3d(0.0, -0.02, -0.28), Eigen::Vector3d(0.02, 0.0, -0.25)};
  return o;
}

}  // namespace testing_motion

// `frames` frames at `fps`; `noise_m` adds Gaussian noise (metres, per
// coordinate) to every joint after forward kinematics.
inline JointArray MakeExportTestMotion(int64_t frames, double fps = 50, double noise_m = 0, uint32_t seed = 7) {
  using Eigen::AngleAxisd;
  using Eigen::Matrix3d;
  using Eigen::Vector3d;
  const auto& parents = H36mParents();
  const auto& rest = testing_motion::RestOffsets();
  // Per joint: rotation axis (fixed), amplitude (rad), frequency (Hz), phase.
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> uni(-1, 1);
  std::array<Vector3d, kNumJoints> axis;
  std::array<double, kNumJoints> amp, freq, phase;
  for (int j = 0; j < kNumJoints; ++j) {
    axis[j] = Vector3d(uni(rng), uni(rng), uni(rng)).normalized();
    amp[j] = 0.35 + 0.35 * std::abs(uni(rng));
    freq[j] = 0.4 + 0.6 * std::abs(uni(rng));
    phase[j] = 3.0 * uni(rng);
  }
  std::normal_distribution<double> noise(0, noise_m > 0 ? noise_m : 1);
  JointArray out(frames);
  for (int64_t f = 0; f < frames; ++f) {
    const double t = f / fps;
    std::array<Matrix3d, kNumJoints> G;
    std::array<Vector3d, kNumJoints> p;
    for (int j = 0; j < kNumJoints; ++j) {
      const Matrix3d R = AngleAxisd(amp[j] * std::sin(2 * M_PI * freq[j] * t + phase[j]), axis[j]).toRotationMatrix();
      if (parents[j] < 0) {
        const double heading = 0.4 * t;
        // Facing along the walking direction, with a smaller wobble.
        const double wobble = 0.3 * amp[j] * std::sin(2 * M_PI * freq[j] * t + phase[j]);
        G[j] = AngleAxisd(heading + M_PI / 2, Vector3d::UnitZ()).toRotationMatrix() *
               AngleAxisd(wobble, axis[j]).toRotationMatrix();
        p[j] = Vector3d(1.5 * std::cos(heading), 1.5 * std::sin(heading), 0.95 + 0.03 * std::sin(4 * t));
      } else {
        G[j] = G[parents[j]] * R;
        p[j] = p[parents[j]] + G[parents[j]] * rest[j];
      }
    }
    for (int j = 0; j < kNumJoints; ++j)
      for (int c = 0; c < 3; ++c) out(f, j, c) = static_cast<float>(p[j][c] + (noise_m > 0 ? noise(rng) : 0.0));
  }
  return out;
}

}  // namespace tripose
