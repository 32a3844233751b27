#include "tripose/calib/synthetic_scene.h"

#include <cmath>
#include <random>

#include <Eigen/Geometry>

#include "tripose/core/error.h"
#include "tripose/core/skeleton.h"

namespace tripose {

void SyntheticSceneOptions::Check() const {
  TRIPOSE_CHECK(num_cameras >= 1 && num_cameras <= 32,
                "SyntheticSceneOptions.num_cameras: expected 1..32, got " << num_cameras);
  TRIPOSE_CHECK(ring_radius_m > 0 && focal_px > 0 && width > 0 && height > 0 && frames >= 1 && fps > 0,
                "SyntheticSceneOptions: radius, focal, image size, frames and fps must be positive");
  TRIPOSE_CHECK(noise_px >= 0 && outlier_fraction >= 0 && outlier_fraction <= 1,
                "SyntheticSceneOptions: noise must be >= 0 and the outlier fraction in [0, 1]");
}

Camera LookAtCamera(const Eigen::Vector3d& centre, const Eigen::Vector3d& target) {
  const Eigen::Vector3d forward = (target - centre).normalized();
  const Eigen::Vector3d right = forward.cross(Eigen::Vector3d::UnitZ()).normalized();
  const Eigen::Vector3d down = forward.cross(right);
  Camera c;
  c.cam_from_world_R.row(0) = right.transpose();
  c.cam_from_world_R.row(1) = down.transpose();
  c.cam_from_world_R.row(2) = forward.transpose();
  c.cam_from_world_t = -c.cam_from_world_R * centre;
  return c;
}

namespace {

// Joint positions of frame time t (seconds), body walking on a circle.
void SkeletonAt(double t, Eigen::Matrix<double, 3, kNumJoints>* X) {
  const auto& L = H36mMeanBoneLengths();
  const double s = 2 * M_PI * t / 1.1;  // gait phase
  auto dir = [](double x, double y, double z) { return Eigen::Vector3d(x, y, z).normalized(); };
  Eigen::Vector3d d[kNumJoints];  // direction of the bone ending at joint j (body frame)
  const double a_r = 0.5 * std::sin(s), a_l = -0.5 * std::sin(s);
  const double b_r = 0.6 * (1 + std::sin(s + 1.0)) / 2, b_l = 0.6 * (1 + std::sin(s + 1.0 + M_PI)) / 2;
  const double raise = 1.3 * (1 + std::sin(0.37 * s)) / 2;
  const double c_l = -0.6 * std::sin(s) + raise, c_r = 0.6 * std::sin(s) + 0.7 * raise * (1 + std::cos(0.23 * s)) / 2;
  d[1] = dir(0, -1, 0);
  d[2] = dir(std::sin(a_r), -0.05, -std::cos(a_r));
  d[3] = dir(std::sin(a_r - b_r), -0.05, -std::cos(a_r - b_r));
  d[4] = dir(0, 1, 0);
  d[5] = dir(std::sin(a_l), 0.05, -std::cos(a_l));
  d[6] = dir(std::sin(a_l - b_l), 0.05, -std::cos(a_l - b_l));
  d[7] = dir(0.15 * std::sin(0.5 * s), 0.1 * std::sin(0.3 * s), 1);
  d[8] = dir(0.05, 0, 1);
  d[9] = dir(0.3, 0, 1);
  d[10] = dir(0.2, 0, 1);
  d[11] = dir(0, 1, -0.1);
  d[12] = dir(std::sin(c_l), 0.2 + 0.3 * raise, -std::cos(c_l));
  d[13] = dir(std::sin(c_l + 0.6), 0.1, -std::cos(c_l + 0.6));
  d[14] = dir(0, -1, -0.1);
  d[15] = dir(std::sin(c_r), -0.2 - 0.2 * raise, -std::cos(c_r));
  d[16] = dir(std::sin(c_r + 0.6), -0.1, -std::cos(c_r + 0.6));
  const auto& parents = H36mParents();
  Eigen::Matrix<double, 3, kNumJoints> body;
  body.col(0) = Eigen::Vector3d(0, 0, 0.95 + 0.03 * std::sin(2 * s) - 0.15 * (1 + std::sin(0.21 * s)) / 2);
  for (int j = 1; j < kNumJoints; ++j) body.col(j) = body.col(parents[j]) + L[j - 1] * d[j];
  // Walk on a circle of radius 1.2 m, with a slow twist of the upper body.
  const double phi = 0.35 * t;
  const Eigen::Vector3d root(1.2 * std::cos(phi), 1.2 * std::sin(phi), 0);
  const double heading = phi + M_PI / 2 + 0.3 * std::sin(0.5 * t);
  Eigen::Matrix3d Rz;
  Rz << std::cos(heading), -std::sin(heading), 0, std::sin(heading), std::cos(heading), 0, 0, 0, 1;
  for (int j = 0; j < kNumJoints; ++j) X->col(j) = Rz * body.col(j) + root;
}

}  // namespace

SyntheticScene MakeSyntheticScene(const SyntheticSceneOptions& o) {
  o.Check();
  SyntheticScene scene;
  std::mt19937_64 rng(o.seed);
  std::normal_distribution<double> gauss(0.0, 1.0);
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  for (int c = 0; c < o.num_cameras; ++c) {
    const double ang = 2 * M_PI * c / o.num_cameras + 0.3 * (uni(rng) - 0.5);
    const double h = o.camera_height_m + 0.8 * (uni(rng) - 0.5);
    const double rad = o.ring_radius_m * (0.9 + 0.2 * uni(rng));
    Camera cam = LookAtCamera(Eigen::Vector3d(rad * std::cos(ang), rad * std::sin(ang), h),
                              Eigen::Vector3d(0.2 * (uni(rng) - 0.5), 0.2 * (uni(rng) - 0.5), 1.0));
    cam.name = "cam" + std::to_string(c);
    cam.width = o.width;
    cam.height = o.height;
    cam.K << o.focal_px * (1 + 0.02 * (uni(rng) - 0.5)), 0, o.width / 2.0 + 10 * (uni(rng) - 0.5), 0,
        o.focal_px * (1 + 0.02 * (uni(rng) - 0.5)), o.height / 2.0 + 10 * (uni(rng) - 0.5), 0, 0, 1;
    cam.dist = {o.k1, o.k2, 0, 0, 0};
    scene.cameras.push_back(cam);
  }
  scene.pose3d_world = JointArray(o.frames, kNumJoints, 3);
  scene.sequence.name = "synthetic";
  scene.sequence.kp2d_px.assign(o.num_cameras, JointArray(o.frames, kNumJoints, 3));
  Eigen::Matrix<double, 3, kNumJoints> X;
  for (int64_t f = 0; f < o.frames; ++f) {
    SkeletonAt(f / o.fps, &X);
    for (int j = 0; j < kNumJoints; ++j) {
      for (int k = 0; k < 3; ++k) scene.pose3d_world(f, j, k) = static_cast<float>(X(k, j));
      for (int c = 0; c < o.num_cameras; ++c) {
        Eigen::Vector2d px = scene.cameras[c].Project(X.col(j));
        px += o.noise_px * Eigen::Vector2d(gauss(rng), gauss(rng));
        if (o.outlier_fraction > 0 && uni(rng) < o.outlier_fraction) {
          const double ang = 2 * M_PI * uni(rng), mag = 30 + 120 * uni(rng);
          px += mag * Eigen::Vector2d(std::cos(ang), std::sin(ang));
        }
        float* p = scene.sequence.kp2d_px[c].at(f, j);
        p[0] = static_cast<float>(px.x());
        p[1] = static_cast<float>(px.y());
        p[2] = static_cast<float>(0.75 + 0.25 * uni(rng));
      }
    }
  }
  return scene;
}

}  // namespace tripose
