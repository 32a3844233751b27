#include "tripose/calib/bundle_adjustment.h"

#include <random>

#include <gtest/gtest.h>

#include "tripose/calib/synthetic_scene.h"
#include "tripose/core/error.h"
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

// A noisy scene (with outliers) in camera 0's world, the other cameras
// rotated by about 0.01 rad and the points moved by point_jitter m
// (per axis, normal), the gauge on camera 1.
BAProblem NoisyStart(int frames, double noise_px, double outliers, uint64_t scene_seed, unsigned perturb_seed,
                     double point_jitter) {
  SyntheticSceneOptions so;
  so.frames = frames;
  so.noise_px = noise_px;
  so.outlier_fraction = outliers;
  so.seed = scene_seed;
  BAProblem start = MakeProblem(MakeSyntheticScene(so));
  ToCamera0World(&start.cameras, &start.points);
  std::mt19937 rng(perturb_seed);
  std::normal_distribution<double> g(0, 1);
  for (size_t c = 1; c < start.cameras.size(); ++c)
    start.cameras[c].cam_from_world_R =
        AngleAxisToRotation(0.01 * Eigen::Vector3d(g(rng), g(rng), g(rng))) * start.cameras[c].cam_from_world_R;
  if (point_jitter > 0)
    for (Eigen::Vector3d& X : start.points) X += point_jitter * Eigen::Vector3d(g(rng), g(rng), g(rng));
  start.gauge_camera = 1;
  return start;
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

// With noise and outliers the Huber loss makes Levenberg-Marquardt crawl:
// the steps shrink geometrically, so the cost keeps changing by more than the
// function tolerance long after the cameras stopped moving. camera_tolerance
// ends the solve there, with the cameras of the full 50 iterations (to what
// the crawl's remaining steps can add up to).
TEST(BundleAdjustment, StopsWhenTheCamerasSettle) {
  const BAProblem start = NoisyStart(80, 4.0, 0.08, 5, 4, 0.0);
  BundleAdjustmentOptions full;
  full.camera_tolerance = 0;
  BAProblem a = start;
  const BundleAdjustmentSummary sa = BundleAdjust(full, &a);
  BundleAdjustmentOptions settle;
  settle.camera_tolerance = 1e-5;
  BAProblem b = start;
  const BundleAdjustmentSummary sb = BundleAdjust(settle, &b);
  ASSERT_TRUE(sa.success && sb.success) << sa.BriefReport() << "\n" << sb.BriefReport();
  EXPECT_EQ(sa.termination, "NO_CONVERGENCE") << sa.BriefReport();  // the crawl
  EXPECT_FALSE(sa.stopped_by_camera_tolerance);
  EXPECT_TRUE(sb.stopped_by_camera_tolerance) << sb.BriefReport();
  EXPECT_LT(sb.iterations, sa.iterations - 10) << sa.BriefReport() << "\n" << sb.BriefReport();
  EXPECT_NE(sb.BriefReport().find("cameras settled"), std::string::npos);
  for (size_t c = 1; c < a.cameras.size(); ++c) {
    // 0.57 deg of perturbation; 1e-5 rad per step left.
    EXPECT_LT(RotationErrorDeg(a.cameras[c].cam_from_world_R, b.cameras[c].cam_from_world_R), 0.02) << c;
    EXPECT_LT((a.cameras[c].cam_from_world_t - b.cameras[c].cam_from_world_t).norm(),
              1e-3 * a.cameras[c].cam_from_world_t.norm())
        << c;
  }
  EXPECT_LT(sb.final_cost, sa.final_cost * (1 + 1e-3));
  BundleAdjustmentOptions bad;
  bad.camera_tolerance = -1;
  EXPECT_THROW(bad.Check(), Error);
}

// The points' partial sums go by fixed chunks, not by thread: any thread
// count gives the same bits (here 5,100 points in 16 chunks).
TEST(BundleAdjustment, TheResultDoesNotDependOnTheThreadCount) {
  const BAProblem start = NoisyStart(300, 3.0, 0.05, 9, 8, 0.01);
  std::vector<BAProblem> out;
  std::vector<BundleAdjustmentSummary> sums;
  for (const int threads : {1, 2, 3}) {
    BundleAdjustmentOptions o;
    o.threads = threads;
    out.push_back(start);
    sums.push_back(BundleAdjust(o, &out.back()));
    ASSERT_TRUE(sums.back().success) << sums.back().BriefReport();
  }
  for (size_t k = 1; k < out.size(); ++k) {
    EXPECT_EQ(sums[k].iterations, sums[0].iterations);
    EXPECT_EQ(sums[k].final_cost, sums[0].final_cost);
    for (size_t c = 0; c < start.cameras.size(); ++c) {
      EXPECT_EQ(out[k].cameras[c].cam_from_world_R, out[0].cameras[c].cam_from_world_R) << c;
      EXPECT_EQ(out[k].cameras[c].cam_from_world_t, out[0].cameras[c].cam_from_world_t) << c;
    }
    int differ = 0;
    for (size_t i = 0; i < start.points.size(); ++i) differ += out[k].points[i] != out[0].points[i];
    EXPECT_EQ(differ, 0);
  }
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

// The rotation sigmas of compute_covariance are the spread the rotations
// really have: over 24 noise draws of the same scene (2 px, no outliers, a
// Huber scale far above the residuals, so least squares), the RMS rotation
// error of cameras 1-3 against the truth matches the mean predicted sigma.
TEST(BundleAdjustment, RotationSigmasMatchTheSpreadOverNoiseDraws) {
  double sum_err2 = 0, sum_sigma = 0;
  int n = 0;
  for (int draw = 0; draw < 24; ++draw) {
    SyntheticSceneOptions so;
    so.frames = 30;
    so.noise_px = 2.0;
    so.seed = 100 + draw;
    const SyntheticScene scene = MakeSyntheticScene(so);
    BAProblem p = MakeProblem(scene);
    ToCamera0World(&p.cameras, &p.points);
    const std::vector<Camera> truth = p.cameras;
    p.gauge_camera = 1;
    BundleAdjustmentOptions o;
    o.loss_px = 1000;
    o.compute_covariance = true;
    o.camera_tolerance = 0;
    const BundleAdjustmentSummary s = BundleAdjust(o, &p);
    ASSERT_TRUE(s.success) << s.BriefReport();
    ASSERT_EQ(s.rotation_sigma_deg.size(), truth.size());
    EXPECT_EQ(s.rotation_sigma_deg[0], 0.0);
    for (size_t c = 1; c < truth.size(); ++c) {
      ASSERT_TRUE(std::isfinite(s.rotation_sigma_deg[c])) << c;
      const double e = RotationErrorDeg(p.cameras[c].cam_from_world_R, truth[c].cam_from_world_R);
      sum_err2 += e * e;
      sum_sigma += s.rotation_sigma_deg[c];
      ++n;
    }
  }
  const double rms = std::sqrt(sum_err2 / n), sigma = sum_sigma / n;
  std::printf("rotation error RMS %.4f deg, mean predicted sigma %.4f deg (ratio %.2f)\n", rms, sigma, rms / sigma);
  EXPECT_GT(rms / sigma, 0.7);
  EXPECT_LT(rms / sigma, 1.4);
  // Without a gauge on the scale the system is rank deficient: no sigma.
  SyntheticSceneOptions so;
  so.frames = 30;
  so.noise_px = 2.0;
  const SyntheticScene scene = MakeSyntheticScene(so);
  BAProblem p = MakeProblem(scene);
  ToCamera0World(&p.cameras, &p.points);
  p.gauge_camera = -1;
  BundleAdjustmentOptions o;
  o.compute_covariance = true;
  const BundleAdjustmentSummary s = BundleAdjust(o, &p);
  ASSERT_TRUE(s.success);
  EXPECT_TRUE(std::isnan(s.rotation_sigma_deg[1])) << s.rotation_sigma_deg[1];
}

}  // namespace
}  // namespace tripose
