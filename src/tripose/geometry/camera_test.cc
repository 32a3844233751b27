#include "tripose/geometry/camera.h"

#include <array>
#include <cmath>
#include <vector>

#include <gtest/gtest.h>
#include <Eigen/Geometry>

#include "tripose/core/error.h"

namespace tripose {
namespace {

// The fixed-point iteration Undistort used before (cv::undistortPoints'), run
// to convergence: the reference.
Eigen::Vector2d FixedPointUndistort(const Camera& c, const Eigen::Vector2d& d) {
  Eigen::Vector2d n = d;
  for (int it = 0; it < 500; ++it) {
    const double x = n.x(), y = n.y(), r2 = x * x + y * y;
    const double radial = 1 + c.dist[0] * r2 + c.dist[1] * r2 * r2 + c.dist[4] * r2 * r2 * r2;
    const double dx = 2 * c.dist[2] * x * y + c.dist[3] * (r2 + 2 * x * x);
    const double dy = c.dist[2] * (r2 + 2 * y * y) + 2 * c.dist[3] * x * y;
    n = Eigen::Vector2d((d.x() - dx) / radial, (d.y() - dy) / radial);
  }
  return n;
}

TEST(Camera, UndistortInvertsDistortAndMatchesTheFixedPoint) {
  // Human3.6M-like lens (barrel with tangential terms), a pincushion and a
  // strong barrel; points over the image out to the corners.
  const std::vector<std::array<double, 5>> lenses = {{-0.207, 0.248, -0.0016, -0.0009, -0.0031},
                                                     {0.12, 0.03, 0.001, -0.002, 0.0},
                                                     {-0.38, 0.12, 0.0, 0.0, 0.0}};
  int checked = 0;
  for (const auto& k : lenses) {
    Camera c;
    for (int i = 0; i < 5; ++i) c.dist[i] = k[i];
    for (double x = -0.7; x <= 0.7; x += 0.05)
      for (double y = -0.5; y <= 0.5; y += 0.05) {
        const Eigen::Vector2d n(x, y);
        const Eigen::Vector2d d = c.Distort(n);
        const Eigen::Vector2d u = c.Undistort(d);
        EXPECT_LT((u - n).norm(), 1e-10) << "lens k1 " << k[0] << " at " << x << ", " << y;
        EXPECT_LT((u - FixedPointUndistort(c, d)).norm(), 1e-10) << "lens k1 " << k[0] << " at " << x << ", " << y;
        ++checked;
      }
  }
  EXPECT_GT(checked, 1000);
  // Past the strong barrel's monotone range (r > 1 / sqrt(3 * 0.38) ~ 0.94 for
  // k1 alone) Distort folds back: the point returned is still a preimage
  // inside the range, never the folded one.
  Camera c;
  c.dist[0] = -0.38;
  const Eigen::Vector2d d = c.Distort({0.5, 0.0});
  EXPECT_LT((c.Undistort(d) - Eigen::Vector2d(0.5, 0.0)).norm(), 1e-10);
}

TEST(Camera, WorldToCamPosesTransformsEveryJointAndKeepsMissingOnesMissing) {
  Camera cam;
  cam.cam_from_world_R = Eigen::AngleAxisd(0.7, Eigen::Vector3d(0.2, 1, 0.1).normalized()).toRotationMatrix();
  cam.cam_from_world_t = Eigen::Vector3d(0.3, -0.2, 4.0);
  JointArray world(2);
  for (size_t i = 0; i < world.data.size(); ++i) world.data[i] = 0.01f * static_cast<float>(i) - 0.5f;
  world(1, 4, 1) = std::nanf("");  // one coordinate missing: the whole joint is
  const JointArray c = WorldToCamPoses(world, cam);
  ASSERT_EQ(c.shape(), world.shape());
  for (int64_t f = 0; f < 2; ++f)
    for (int j = 0; j < kNumJoints; ++j) {
      if (f == 1 && j == 4) {
        for (int k = 0; k < 3; ++k) EXPECT_TRUE(std::isnan(c(f, j, k)));
        continue;
      }
      const Eigen::Vector3d X(world(f, j, 0), world(f, j, 1), world(f, j, 2));
      const Eigen::Vector3d Y = cam.cam_from_world_R * X + cam.cam_from_world_t;
      for (int k = 0; k < 3; ++k) EXPECT_NEAR(c(f, j, k), Y[k], 1e-5);
    }
  EXPECT_THROW(WorldToCamPoses(JointArray(1, kNumJoints, 2), cam), Error);
}

}  // namespace
}  // namespace tripose
