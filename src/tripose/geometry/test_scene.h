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

// The 8-point normal matrix A^T A of n correspondences in their Hartley frame
// (as EightPointSolve builds it): cameras 0 and 1 of RingRig(4), points
// uniform in a box of the given half-size around (0, 0, 1), pixel noise.
inline Eigen::Matrix<double, 9, 9> HartleyNormalMatrix(int n, double noise_px, const Eigen::Vector3d& half, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> noise(0.0, noise_px > 0 ? noise_px : 1.0);
  const auto rig = RingRig(4);
  std::vector<Eigen::Vector2d> a, b;
  for (const auto& X : RandomPoints(n, &rng, {0, 0, 1.0}, half)) {
    Eigen::Vector2d p1 = rig[0].Project(X), p2 = rig[1].Project(X);
    if (noise_px > 0) {
      p1 += Eigen::Vector2d(noise(rng), noise(rng));
      p2 += Eigen::Vector2d(noise(rng), noise(rng));
    }
    a.push_back(rig[0].PixelToNormalized(p1));
    b.push_back(rig[1].PixelToNormalized(p2));
  }
  auto frame = [n](std::vector<Eigen::Vector2d>* x) {
    Eigen::Vector2d c = Eigen::Vector2d::Zero();
    for (const auto& p : *x) c += p / n;
    double d = 0;
    for (const auto& p : *x) d += (p - c).norm() / n;
    for (auto& p : *x) p = std::sqrt(2.0) * (p - c) / d;
  };
  frame(&a);
  frame(&b);
  Eigen::Matrix<double, 9, 9> M = Eigen::Matrix<double, 9, 9>::Zero();
  for (int i = 0; i < n; ++i) {
    Eigen::Matrix<double, 9, 1> r;
    r << b[i].x() * a[i].x(), b[i].x() * a[i].y(), b[i].x(), b[i].y() * a[i].x(), b[i].y() * a[i].y(), b[i].y(),
        a[i].x(), a[i].y(), 1.0;
    M += r * r.transpose();
  }
  return M;
}

inline Eigen::Matrix<double, 3, 4> NormalizedProjection(const Camera& cam) {
  Eigen::Matrix<double, 3, 4> P;
  P.leftCols<3>() = cam.cam_from_world_R;
  P.col(3) = cam.cam_from_world_t;
  return P;
}

}  // namespace testing_scene
}  // namespace tripose
