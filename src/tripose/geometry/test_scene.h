// Small synthetic scenes for the geometry tests and benchmarks (header only).
// The full generator lives in synth/ (a higher layer); geometry tests cannot
// use it, so this is the minimal rig + points they need.
#pragma once

#include <cmath>
#include <random>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "tripose/geometry/camera.h"

namespace tripose {
namespace testing_scene {

// Camera at `center` looking at `target` (z forward, y down), world up +Z.
inline Camera LookAtCamera(const Eigen::Vector3d& center, const Eigen::Vector3d& target, double focal_px,
                           int width = 1000, int height = 1000) {
  Camera cam;
  cam.width = width;
  cam.height = height;
  cam.K << focal_px, 0, 0.5 * width, 0, focal_px, 0.5 * height, 0, 0, 1;
  const Eigen::Vector3d z = (target - center).normalized();
  Eigen::Vector3d x = z.cross(Eigen::Vector3d(0, 0, 1));
  if (x.norm() < 1e-6) x = Eigen::Vector3d(1, 0, 0);
  x.normalize();
  const Eigen::Vector3d y = z.cross(x);
  cam.cam_from_world_R.row(0) = x.transpose();
  cam.cam_from_world_R.row(1) = y.transpose();
  cam.cam_from_world_R.row(2) = z.transpose();
  cam.cam_from_world_t = -cam.cam_from_world_R * center;
  return cam;
}

// n cameras on a ring of `radius` metres at `height`, looking at (0, 0, 1).
inline std::vector<Camera> RingRig(int n, double radius = 4.5, double height = 1.6, double focal_px = 1150.0,
                                   double phase = 0.3) {
  std::vector<Camera> cams;
  for (int i = 0; i < n; ++i) {
    const double a = phase + 2 * M_PI * i / n;
    cams.push_back(LookAtCamera({radius * std::cos(a), radius * std::sin(a), height}, {0, 0, 1.0}, focal_px));
  }
  return cams;
}

// Points uniform in a box of half-size `half` around `center`.
inline std::vector<Eigen::Vector3d> RandomPoints(int n, std::mt19937_64* rng,
                                                 const Eigen::Vector3d& center = {0, 0, 1.0},
                                                 const Eigen::Vector3d& half = {0.6, 0.6, 0.9}) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<Eigen::Vector3d> pts(static_cast<size_t>(n));
  for (auto& p : pts) p = center + Eigen::Vector3d(u(*rng) * half.x(), u(*rng) * half.y(), u(*rng) * half.z());
  return pts;
}

inline Eigen::Matrix3d RandomRotation(std::mt19937_64* rng, double max_angle_rad = M_PI) {
  std::normal_distribution<double> n(0.0, 1.0);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const Eigen::Vector3d axis = Eigen::Vector3d(n(*rng), n(*rng), n(*rng)).normalized();
  return Eigen::AngleAxisd(max_angle_rad * u(*rng), axis).toRotationMatrix();
}

inline Eigen::Matrix<double, 3, 4> NormalizedProjection(const Camera& cam) {
  Eigen::Matrix<double, 3, 4> P;
  P.leftCols<3>() = cam.cam_from_world_R;
  P.col(3) = cam.cam_from_world_t;
  return P;
}

}  // namespace testing_scene
}  // namespace tripose
