#include "tripose/calib/bundle_adjustment.h"

#include <random>

#include <gtest/gtest.h>

#include "tripose/calib/synthetic_scene.h"
#include "tripose/geometry/rotation.h"

namespace tripose {
namespace {

BAProblem MakeProblem(const SyntheticScene& scene) {
  BAProblem p;
  p.cameras = scene.cameras;
  for (int64_t f = 0; f < scene.pose3d_world.frames; ++f)
    for (int j = 0; j < kNumJoints; ++j) {
      const Eigen::Vector3d X(scene.pose3d_world(f, j, 0), scene.pose3d_world(f, j, 1), scene.pose3d_world(f, j, 2));
      p.points.push_back(X);
      for (size_t c = 0; c < scene.cameras.size(); ++c) {
        BAObservation o;
        o.camera = static_cast<int>(c);
        o.point = static_cast<int64_t>(p.points.size()) - 1;
        o.kp2d_px = Eigen::Vector2d(scene.sequence.kp2d_px[c](f, j, 0), scene.sequence.kp2d_px[c](f, j, 1));
        o.weight = scene.sequence.kp2d_px[c](f, j, 2);
        p.observations.push_back(o);
      }
    }
  return p;
}

// Moves the world into camera 0's frame (the BA's gauge).
void ToCamera0World(std::vector<Camera>* cams, std::vector<Eigen::Vector3d>* points) {
  const Eigen::Matrix3d R0 = (*cams)[0].cam_from_world_R;
  const Eigen::Vector3d t0 = (*cams)[0].cam_from_world_t;
  for (Camera& c : *cams) {
    // new cam_from_world' = cam_from_world o world_from_cam0
    c.cam_from_world_t = c.cam_from_world_t - c.cam_from_world_R * R0.transpose() * t0;
    c.cam_from_world_R = c.cam_from_world_R * R0.transpose();
  }
  for (Eigen::Vector3d& X : *points) X = R0 * X + t0;
}

TEST(BundleAdjustment, ConvergesFromAPerturbedRig) {
  SyntheticSceneOptions so;
  so.frames = 40;
  const SyntheticScene scene = MakeSyntheticScene(so);
  BAProblem p = MakeProblem(scene);
  ToCamera0World(&p.cameras, &p.points);
  const std::vector<Camera> truth = p.cameras;
  std::mt19937 rng(3);
  std::normal_distribution<double> g(0, 1);
  for (size_t c = 1; c < p.cameras.size(); ++c) {
    p.cameras[c].cam_from_world_R =
        AngleAxisToRotation(0.02 * Eigen::Vector3d(g(rng), g(rng), g(rng))) * p.cameras[c].cam_from_world_R;
    if (c != 1) p.cameras[c].cam_from_world_t += 0.1 * Eigen::Vector3d(g(rng), g(rng), g(rng));
  }
  for (Eigen::Vector3d& X : p.points) X += 0.02 * Eigen::Vector3d(g(rng), g(rng), g(rng));
  p.gauge_camera = 1;
  const double t1 = p.cameras[1].cam_from_world_t.norm();
  BundleAdjustmentOptions o;
  const BundleAdjustmentSummary s = BundleAdjust(o, &p);
  ASSERT_TRUE(s.success) << s.BriefReport();
  EXPECT_LT(s.final_cost, 1e-6 * s.initial_cost);
  EXPECT_NEAR(p.cameras[1].cam_from_world_t.norm(), t1, 1e-9);  // gauge held
  for (size_t c = 1; c < p.cameras.size(); ++c) {
    EXPECT_LT(RotationErrorDeg(p.cameras[c].cam_from_world_R, truth[c].cam_from_world_R), 1e-3);
    EXPECT_LT((p.cameras[c].cam_from_world_t - truth[c].cam_from_world_t).norm(), 1e-4);
  }
  const std::vector<double> e = ReprojectionErrorsPx(p);
  for (double x : e) EXPECT_LT(x, 1e-3);
}

TEST(BundleAdjustment, RefinesTheFocalLength) {
  SyntheticSceneOptions so;
  so.frames = 60;  // exact 2D: the focal is only weakly observable (it trades against depth)
  const SyntheticScene scene = MakeSyntheticScene(so);
  BAProblem p = MakeProblem(scene);
  ToCamera0World(&p.cameras, &p.points);
  const double f_true = p.cameras[2].K(0, 0);
  p.cameras[2].K(0, 0) *= 1.04;
  p.cameras[2].K(1, 1) *= 1.04;
  p.gauge_camera = 1;
  BundleAdjustmentOptions o;
  o.refine_focal = true;
  const BundleAdjustmentSummary s = BundleAdjust(o, &p);
  ASSERT_TRUE(s.success) << s.BriefReport();
  EXPECT_NEAR(p.cameras[2].K(0, 0) / f_true, 1.0, 1e-4);
  // Without focal refinement the wrong focal stays and costs more.
  BAProblem q = MakeProblem(scene);
  ToCamera0World(&q.cameras, &q.points);
  q.cameras[2].K(0, 0) *= 1.04;
  q.cameras[2].K(1, 1) *= 1.04;
  q.gauge_camera = 1;
  o.refine_focal = false;
  o.loss_px = s.loss_px;
  const BundleAdjustmentSummary s2 = BundleAdjust(o, &q);
  EXPECT_LT(s.final_cost, 1e-5) << s.BriefReport();  // float32 pixels: ~1e-5 px rounding
  EXPECT_GT(s2.final_cost, 100 * std::max(s.final_cost, 1e-9)) << s.BriefReport() << "\n" << s2.BriefReport();
}

}  // namespace
}  // namespace tripose
