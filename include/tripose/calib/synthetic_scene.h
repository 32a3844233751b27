// A small synthetic scene for the calibration layer's own tests and
// benchmarks (the full generator is synth/, a higher layer): cameras on a
// ring looking at the centre, a procedural walking-and-waving H36M-17
// skeleton with the prior's bone lengths, and its noisy projections.
// World Z up, metres.
#pragma once

#include <cstdint>
#include <vector>

#include "tripose/calib/observations.h"
#include "tripose/core/joint_array.h"
#include "tripose/geometry/camera.h"

namespace tripose {

struct SyntheticSceneOptions {
  int num_cameras = 4;
  double ring_radius_m = 5.0;    // camera distance from the centre
  double camera_height_m = 1.6;  // mean camera height (each camera gets +-0.4 m)
  double focal_px = 1150.0;
  int width = 1000, height = 1000;  // pixels; the principal point is near the centre
  double k1 = -0.2, k2 = 0.2;       // radial distortion (0 for none)
  int64_t frames = 200;
  double fps = 50.0;
  double noise_px = 0.0;          // Gaussian pixel noise per axis
  double outlier_fraction = 0.0;  // fraction of keypoints moved 30..150 px
  uint64_t seed = 1;
  void Check() const;
};

struct SyntheticScene {
  std::vector<Camera> cameras;  // true intrinsics and extrinsics (cam_from_world)
  JointArray pose3d_world;      // (F,17,3) metres
  MultiViewSequence sequence;   // its 2D keypoints per camera, confidence in [0.75, 1]
};

SyntheticScene MakeSyntheticScene(const SyntheticSceneOptions& options);

// Camera at `centre` looking at `target` (world Z up, image y down).
Camera LookAtCamera(const Eigen::Vector3d& centre, const Eigen::Vector3d& target);

}  // namespace tripose
