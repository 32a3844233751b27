// Pose2Sim / anipose camera calibration TOML, read and written.
//
//   [cam_01]
//   name = "cam_01"
//   size = [ 1088.0, 1920.0]                      # [width, height] in pixels
//   matrix = [ [ fx, 0.0, cx], [ 0.0, fy, cy], [ 0.0, 0.0, 1.0]]
//   distortions = [ k1, k2, p1, p2]               # OpenCV order; 4 or 5 (k3) values
//   rotation = [ rx, ry, rz]                      # Rodrigues vector of R (world to camera)
//   translation = [ tx, ty, tz]                   # t of [R|t], metres in Pose2Sim
//   fisheye = false
//
//   [metadata]
//   adjusted = false
//   error = 0.0
//
// Facts this relies on (checked on the Pose2Sim demo, S00_Calibration/
// Calib_qualisys.toml): `size` is [width, height] (the videos are portrait
// 1088x1920 and cx ~ 533, cy ~ 950); rotation and translation map world to
// camera (Pose2Sim builds P = K [R(rotation) | translation]); translations are
// metres. anipose writes the same keys with 5 distortions and translations in
// the board's unit (often mm): pass metres_per_unit (0.001 for mm).
//
// Reading: every top-level table except [metadata] is a camera, in file
// order (cameras are matched to detector folders in that order). `name`
// defaults to the table key. Fisheye cameras are rejected (the camera model
// is OpenCV's pinhole + Brown). Every problem throws one Error line naming the
// file, the table and the field.
//
// Writing (Pose2Sim compatible): the same keys, the table key is the camera
// name (quoted when it is not a bare TOML key), 4 distortions when k3 is 0
// (5 otherwise; OpenCV and Pose2Sim accept both), numbers in their shortest
// exact form, so a write/read round trip is bit-exact for size, K,
// distortions and translation; the rotation goes through its Rodrigues vector
// and comes back within ~1e-15. A skew, if any, is kept in matrix[0][1].
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include "tripose/geometry/camera.h"

namespace tripose {

struct TomlCalibration {
  std::vector<Camera> cameras;  // file order; K, dist, cam_from_world R and t (metres)
  bool has_metadata = false;
  bool adjusted = false;  // [metadata] adjusted
  double error_px = 0.0;  // [metadata] error (Pose2Sim: mean reprojection error, px)
};

// toml11's messages span several lines with a source excerpt; this keeps the
// first line (without the "[error] toml::fn:" prefix) and the line number.
std::string OneLineTomlError(const std::string& what);

TomlCalibration ParseCalibrationToml(const std::string& text, const std::string& name, double metres_per_unit = 1.0);
TomlCalibration ReadCalibrationToml(const std::string& path, double metres_per_unit = 1.0);

std::string CalibrationTomlToString(const TomlCalibration& calibration);
// Atomic write of CalibrationTomlToString.
void WriteCalibrationToml(const std::string& path, const TomlCalibration& calibration);
void WriteCalibrationToml(const std::string& path, const std::vector<Camera>& cameras, double error_px = 0.0);

// Rodrigues vector <-> rotation matrix (R = exp([r]x), |r| the angle in radians).
Eigen::Matrix3d RotationFromRodrigues(const Eigen::Vector3d& r);
Eigen::Vector3d RodriguesFromRotation(const Eigen::Matrix3d& R);

}  // namespace tripose
