// Pinhole camera with OpenCV's Brown distortion (k1, k2, p1, p2, k3).
//
// [R|t] maps world to camera: point_in_cam = cam_from_world_R * point_in_world
// + cam_from_world_t, with t in metres. Pixel projection:
//   x = X/Z, y = Y/Z, r2 = x^2 + y^2
//   xd = x (1 + k1 r2 + k2 r2^2 + k3 r2^3) + 2 p1 x y + p2 (r2 + 2 x^2)
//   yd = y (1 + k1 r2 + k2 r2^2 + k3 r2^3) + p1 (r2 + 2 y^2) + 2 p2 x y
//   u = fx xd + s yd + cx, v = fy yd + cy
// (the same model as cv::projectPoints).
#pragma once

#include <array>
#include <string>

#include <Eigen/Core>

#include "tripose/core/joint_array.h"

namespace tripose {

struct Camera {
  std::string name;
  int width = 0;   // pixels
  int height = 0;  // pixels
  Eigen::Matrix3d K = Eigen::Matrix3d::Identity();
  std::array<double, 5> dist{{0, 0, 0, 0, 0}};  // k1 k2 p1 p2 k3 (OpenCV order)
  Eigen::Matrix3d cam_from_world_R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d cam_from_world_t = Eigen::Vector3d::Zero();  // metres
  // The focal length is a guess (an image size and an assumed field of
  // view), not a calibration: self-calibration refines it by default (the
  // role of COLMAP's Camera::has_prior_focal_length, inverted).
  bool focal_is_guess = false;
  // The focal length was estimated from the keypoints by self-calibration
  // (it started as a guess); cameras.json says so ("focal_estimated").
  bool focal_estimated = false;
  // Unsynchronised cameras: this camera's frame f + time_offset_frames shows
  // the instant of the rig's frame f (camera 0's timeline); cameras.json
  // "time_offset_frames" (calib/sync.h).
  double time_offset_frames = 0.0;

  bool HasDistortion() const;
  double MeanFocal() const { return 0.5 * (K(0, 0) + K(1, 1)); }
  Eigen::Vector3d CenterInWorld() const { return -cam_from_world_R.transpose() * cam_from_world_t; }

  Eigen::Vector3d WorldToCam(const Eigen::Vector3d& point_in_world) const {
    return cam_from_world_R * point_in_world + cam_from_world_t;
  }
  // Distorts an ideal normalised point (x/z, y/z).
  Eigen::Vector2d Distort(const Eigen::Vector2d& normalized) const;
  // Inverse of Distort: Newton's method, checked by distorting back; else
  // fixed-point iteration (as cv::undistortPoints).
  Eigen::Vector2d Undistort(const Eigen::Vector2d& distorted_normalized) const;
  // Normalised (undistorted) coordinates of a pixel.
  Eigen::Vector2d PixelToNormalized(const Eigen::Vector2d& kp2d_px) const;
  // Pixel of an ideal normalised point (applies distortion then K).
  Eigen::Vector2d NormalizedToPixel(const Eigen::Vector2d& normalized) const;
  // Projects a world point to pixels (with distortion). Points behind the
  // camera still get a pixel; check WorldToCam(p).z() > 0 when it matters.
  Eigen::Vector2d Project(const Eigen::Vector3d& point_in_world) const;
};

// Every joint of (frames x joints x 3) world poses in the camera's frame
// (metres). A joint with any non-finite coordinate (missing) comes out as
// three NaN.
JointArray WorldToCamPoses(const JointArray& world, const Camera& cam);

// Gauge-free rig comparison: for every pair (i < j) of `estimated` whose two
// cameras `reference` also has (matched by name), the angle in degrees
// between the relative rotations R_j R_i^T of the two rigs.
std::vector<double> RelativeRotationErrorsDeg(const std::vector<Camera>& estimated,
                                              const std::vector<Camera>& reference);

// A detection this far beyond an image edge, as a share of the image size,
// is not a detection of anything in view: readers treat it as missing.
constexpr double kOutsideImageMargin = 0.25;

// True when (x, y) px lies more than kOutsideImageMargin x the image size
// beyond an edge of a width x height image.
inline bool FarOutsideImage(double x, double y, int width, int height) {
  const double mx = kOutsideImageMargin * width, my = kOutsideImageMargin * height;
  return x < -mx || x > width + mx || y < -my || y > height + my;
}

}  // namespace tripose
