// Virtual camera rigs for the synthetic generator: the Human3.6M rig of any
// subject (numbers embedded, synth/h36m_cameras_data.h), N cameras on a
// ring, N cameras placed at random, and the rig strings "h36m:S1" /
// "ring:4" / "random:4" of `tripose synth --rig`.
//
// Human3.6M conversion. The calibration gives, per camera, a unit
// quaternion q (w,x,y,z) rotating camera-frame vectors into the world and
// the camera centre C in world millimetres (world Z up). Then
//   cam_from_world_R = R(q)^T,  cam_from_world_t = -R(q)^T C / 1000  (metres).
// (S2-S4 and S10 come as a camera-to-world matrix R and C in metres: the same
// formula.) Intrinsics are shared by all subjects.
//
// Distortion. H36M's model (VideoPose3D project_to_2d), for x = X/Z, y = Y/Z,
// r2 = x^2 + y^2, radial = 1 + k1 r2 + k2 r2^2 + k3 r2^3:
//   xd = x (radial + t0 x + t1 y) + t0 r2 = x radial + t0 (r2 + x^2) + t1 x y
//   yd = y (radial + t0 x + t1 y) + t1 r2 = y radial + t1 (r2 + y^2) + t0 x y
// OpenCV's Brown model (geometry/camera.h):
//   xd = x radial + 2 p1 x y + p2 (r2 + 2 x^2)
//   yd = y radial + p1 (r2 + 2 y^2) + 2 p2 x y
// k1, k2, k3 carry over unchanged. The two models cannot be equal for any
// p1, p2; the order p1 = t1, p2 = t0 makes the dominant terms agree (the r2
// term of xd has coefficient t0 in both, that of yd t1 in both); OpenCV's xd
// then exceeds H36M's by t0 x^2 + t1 x y, and yd by t1 y^2 + t0 x y. Measured
// over the H36M images (rig_test.cc): mean 0.20 px, at most 0.25 px within
// 300 px of the image centre where the subject is, 1.4 px in the far corners;
// the other order is 2.5x worse (3.4 px in the corners). Exact equality would
// need a model the Camera does not have; we keep OpenCV's so that every layer
// shares one camera model. This is also the order mmpose stores the pair in.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "tripose/geometry/camera.h"

namespace tripose {

// "S1", "S2", ... "S11" as embedded (all of S1-S11).
std::vector<std::string> H36mSubjects();
// The 4 cameras of a subject, named by their ids ("54138969", ...), in the
// H36M order. Throws for an unknown subject.
std::vector<Camera> MakeH36mRig(const std::string& subject);

struct RingRigOptions {
  int num_cameras = 4;           // cameras, evenly spaced in azimuth
  double radius_m = 4.0;         // horizontal distance from the origin (m)
  double height_m = 1.6;         // camera height above the floor z = 0 (m)
  double target_height_m = 1.0;  // optical axes pass through (0, 0, target_height_m) (m)
  double focal_px = 1000.0;      // fx = fy (px)
  std::vector<double> focals_px;  // one focal per camera (px); empty: focal_px for all
  int width = 1000;              // image width (px)
  int height = 1000;             // image height (px)
  double azimuth0_deg = 0.0;     // azimuth of camera 0 about +Z, from +X (deg)
  void Check() const;
};

// Camera k at azimuth a_k = azimuth0 + 360 k / N, centre (r cos a, r sin a,
// height), looking at the target with the image x axis horizontal (no roll),
// principal point at the image centre, no distortion. Named "cam0"...
std::vector<Camera> MakeRingRig(const RingRigOptions& options);

// A camera looking from `center` at `target` with no roll (image y points
// down, towards world -Z).
Camera LookAtCamera(const std::string& name, const Eigen::Vector3d& center, const Eigen::Vector3d& target,
                    double focal_px, int width, int height);

// A rig of the kind users set up by hand, drawn at random from `seed`: the
// training data for lifters that must work on rigs they never saw. Camera k
// stands at an azimuth drawn at least `min_separation_deg` from the others
// (when N * separation > 360 the spacing is even with a random jitter), at a
// horizontal distance in [min_distance_m, max_distance_m] and a height in
// [min_height_m, max_height_m] (so the pitch ranges from looking slightly up
// to about 40 deg down), looking at a point near (0, 0, 1 m) (0.3 m jitter
// horizontally, [0.9, 1.1] m high), rolled about its optical axis by a
// uniform angle in [-max_roll_deg, max_roll_deg]. Its image is one of
// 1920x1080, 1280x720, 1080x1920 (portrait), 1000x1000 or 640x480, and its
// focal length makes a 1.8 m person at the look-at distance span a fraction
// in [0.3, 0.7] of the image height (so fx ranges from about 200 to 5,500
// px). Principal point at the image centre, no distortion. Named "cam0"...
// The same options give the same rig on every platform (SplitMix64).
struct RandomRigOptions {
  int num_cameras = 4;
  uint64_t seed = 1;
  double min_distance_m = 2.5;
  double max_distance_m = 7.0;
  double min_height_m = 0.4;
  double max_height_m = 3.2;
  double max_roll_deg = 30.0;
  double min_separation_deg = 30.0;
  void Check() const;
};
std::vector<Camera> MakeRandomRig(const RandomRigOptions& options);

// "h36m:S9" -> MakeH36mRig("S9"); "ring:N" -> MakeRingRig with N cameras and
// the other fields from `ring`; "random:N" -> MakeRandomRig with N cameras
// and the other fields from `random`. Errors name the string.
std::vector<Camera> MakeRig(const std::string& spec, const RingRigOptions& ring = {},
                            const RandomRigOptions& random = {});

// The point closest (least squares) to every camera's optical axis: where
// the rig looks. Its x, y is the "rig centre" synth moves motions to.
Eigen::Vector3d RigFocusPoint(const std::vector<Camera>& cameras);

}  // namespace tripose
