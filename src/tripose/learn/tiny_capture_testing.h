// Test helper (header only, used by learn/ and pipeline/ tests): writes a
// tiny synthetic capture with ground truth, a triangulation directory made
// from the ground truth (small noise, a few missing joints) and a
// cameras.json, so the trainer and the train/infer commands can be tested in
// seconds without the synth and triangulate layers.
//
// Rig: `cameras` cameras on a circle of radius 4 m, 1.4 m high, looking at
// (0, 0, 1), 640x480 pixels, f = 600 px. World Z up. Motion: a standing
// skeleton (H36M mean bone lengths) whose joints move smoothly (sums of
// sinusoids with per-sequence phases) while the body turns and walks.
#pragma once

#include <cmath>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "tripose/core/fs.h"
#include "tripose/core/json.h"
#include "tripose/io/cameras_file.h"
#include "tripose/io/capture.h"

namespace tripose {
namespace testing {

struct TinyCaptureSpec {
  std::vector<std::string> sequences = {"s0", "s1", "s2"};
  std::vector<int64_t> frames = {40, 40, 30};
  int cameras = 3;
  double noise_px = 0.5;       // 2D noise, pixels
  double tri_noise_m = 0.005;  // triangulation noise, metres
  double missing = 0.02;       // fraction of missing 2D joints
  unsigned seed = 7;
  bool with_ground_truth = true;  // write the capture's ground_truth block
};

inline Camera TinyCamera(int c, int n) {
  Camera cam;
  cam.name = "cam" + std::to_string(c);
  cam.width = 640;
  cam.height = 480;
  cam.K << 600, 0, 320, 0, 600, 240, 0, 0, 1;
  const double a = 2 * M_PI * c / n + 0.3;
  const Eigen::Vector3d C(4 * std::cos(a), 4 * std::sin(a), 1.4);
  const Eigen::Vector3d forward = (Eigen::Vector3d(0, 0, 1) - C).normalized();
  const Eigen::Vector3d right = forward.cross(Eigen::Vector3d::UnitZ()).normalized();
  const Eigen::Vector3d down = forward.cross(right);
  cam.cam_from_world_R.row(0) = right.transpose();
  cam.cam_from_world_R.row(1) = down.transpose();
  cam.cam_from_world_R.row(2) = forward.transpose();
  cam.cam_from_world_t = -cam.cam_from_world_R * C;
  return cam;
}

// A standing template in a body frame (x right, y forward, z up), metres.
inline std::vector<Eigen::Vector3d> TinyTemplate() {
  std::vector<Eigen::Vector3d> p(kNumJoints);
  p[kHip] = {0, 0, 0.95};
  p[kRHip] = {-0.13, 0, 0.95};
  p[kRKnee] = {-0.14, 0.02, 0.51};
  p[kRFoot] = {-0.15, 0, 0.07};
  p[kLHip] = {0.13, 0, 0.95};
  p[kLKnee] = {0.14, 0.02, 0.51};
  p[kLFoot] = {0.15, 0, 0.07};
  p[kSpine] = {0, 0, 1.18};
  p[kThorax] = {0, 0, 1.44};
  p[kNeck] = {0, 0.03, 1.55};
  p[kHead] = {0, 0.02, 1.67};
  p[kLShoulder] = {0.16, 0, 1.42};
  p[kLElbow] = {0.20, 0, 1.14};
  p[kLWrist] = {0.22, 0.05, 0.90};
  p[kRShoulder] = {-0.16, 0, 1.42};
  p[kRElbow] = {-0.20, 0, 1.14};
  p[kRWrist] = {-0.22, 0.05, 0.90};
  return p;
}

inline JointArray TinyMotion(int64_t frames, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0, 2 * M_PI);
  const auto tmpl = TinyTemplate();
  double phase[kNumJoints][3], freq[kNumJoints][3];
  for (int j = 0; j < kNumJoints; ++j)
    for (int k = 0; k < 3; ++k) {
      phase[j][k] = u(rng);
      freq[j][k] = 0.05 + 0.1 * u(rng) / (2 * M_PI);
    }
  const double yaw0 = u(rng), turn = 0.02 + 0.03 * u(rng) / (2 * M_PI);
  JointArray a(frames);
  for (int64_t f = 0; f < frames; ++f) {
    const double yaw = yaw0 + turn * f;
    const Eigen::Matrix3d Rz = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    const Eigen::Vector3d root(0.5 * std::cos(0.03 * f + yaw0), 0.5 * std::sin(0.03 * f + yaw0), 0);
    for (int j = 0; j < kNumJoints; ++j) {
      Eigen::Vector3d d(0, 0, 0);
      if (j != kHip)
        for (int k = 0; k < 3; ++k) d[k] = 0.12 * std::sin(freq[j][k] * f + phase[j][k]) * (k == 2 ? 0.3 : 1.0);
      const Eigen::Vector3d p = root + Rz * (tmpl[j] + d);
      for (int k = 0; k < 3; ++k) a(f, j, k) = static_cast<float>(p[k]);
    }
  }
  return a;
}

struct TinyCapturePaths {
  std::string capture, triangulation, cameras;
};

// Writes CAPTURE=root/capture, TRIANG=root/triang (with cameras.json).
inline TinyCapturePaths WriteTinyCapture(const std::string& root, const TinyCaptureSpec& spec = {}) {
  TinyCapturePaths paths{JoinPath(root, "capture"), JoinPath(root, "triang"), JoinPath(root, "triang/cameras.json")};
  std::mt19937 rng(spec.seed);
  std::normal_distribution<double> n01(0, 1);
  std::uniform_real_distribution<double> u01(0, 1);
  Capture cap;
  cap.fps = 50;
  GroundTruth gt;
  RigFile rig;
  for (int c = 0; c < spec.cameras; ++c) {
    Camera cam = TinyCamera(c, spec.cameras);
    gt.cameras[cam.name] = cam;
    rig.cameras.push_back(cam);
    Camera intr = cam;
    intr.cam_from_world_R.setIdentity();
    intr.cam_from_world_t.setZero();
    cap.cameras.push_back(intr);
  }
  std::vector<std::vector<JointArray>> kps;
  Json tri_report;
  tri_report["sequences"] = Json::object();
  for (size_t s = 0; s < spec.sequences.size(); ++s) {
    CaptureSequence seq;
    seq.name = spec.sequences[s];
    seq.frames = spec.frames[s];
    cap.sequences.push_back(seq);
    const JointArray world = TinyMotion(seq.frames, spec.seed * 100 + static_cast<unsigned>(s));
    gt.poses3d_world[seq.name] = world;
    std::vector<JointArray> per_cam;
    JointArray tri_world = world;
    for (auto& v : tri_world.data) v += static_cast<float>(spec.tri_noise_m * n01(rng));
    for (int64_t f = 0; f < world.frames; ++f)
      if (u01(rng) < 0.05) {
        const int j = static_cast<int>(u01(rng) * kNumJoints) % kNumJoints;
        for (int k = 0; k < 3; ++k) tri_world(f, j, k) = NAN;
      }
    WriteJointArray(JoinPath(paths.triangulation, seq.name + "/pose3d_world.npy"), tri_world);
    for (int c = 0; c < spec.cameras; ++c) {
      const Camera& cam = rig.cameras[c];
      JointArray kp(seq.frames), tri_cam(seq.frames);
      for (int64_t f = 0; f < seq.frames; ++f)
        for (int j = 0; j < kNumJoints; ++j) {
          const Eigen::Vector3d p(world(f, j, 0), world(f, j, 1), world(f, j, 2));
          const Eigen::Vector2d px = cam.Project(p);
          const bool miss = u01(rng) < spec.missing;
          kp(f, j, 0) = miss ? NAN : static_cast<float>(px.x() + spec.noise_px * n01(rng));
          kp(f, j, 1) = miss ? NAN : static_cast<float>(px.y() + spec.noise_px * n01(rng));
          kp(f, j, 2) = miss ? 0.f : 0.9f;
          const Eigen::Vector3d q =
              cam.WorldToCam(Eigen::Vector3d(tri_world(f, j, 0), tri_world(f, j, 1), tri_world(f, j, 2)));
          for (int k = 0; k < 3; ++k) tri_cam(f, j, k) = static_cast<float>(q[k]);
        }
      per_cam.push_back(kp);
      WriteJointArray(JoinPath(paths.triangulation, seq.name + "/" + cam.name + ".pose3d_cam.npy"), tri_cam);
    }
    kps.push_back(per_cam);
    tri_report["sequences"][seq.name] = {{"frames", seq.frames}};
  }
  WriteCapture(paths.capture, cap, kps, spec.with_ground_truth ? &gt : nullptr);
  WriteCamerasFile(paths.cameras, rig);
  tri_report["format"] = "tripose-triangulation";
  WriteJsonFile(JoinPath(paths.triangulation, "triangulation.json"), tri_report);
  return paths;
}

}  // namespace testing
}  // namespace tripose
