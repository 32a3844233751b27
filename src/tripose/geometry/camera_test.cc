#include "tripose/geometry/camera.h"

#include <cmath>

#include <gtest/gtest.h>
#include <Eigen/Geometry>

#include "tripose/core/error.h"

namespace tripose {
namespace {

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
