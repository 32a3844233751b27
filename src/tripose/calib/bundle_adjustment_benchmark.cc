// Speed of BundleAdjust against Ceres on the same problem, in one process:
//   build/src/tripose/calib/bench_calib_bundle_adjustment --benchmark_counters_tabular=true
// The problem: the calibration layer's synthetic 4-camera scene, FRAMES
// frames x 17 joints (one point each), 5 px noise and 4% outliers, every
// camera but camera 0 rotated by about 0.6 deg and the points moved by 2 cm;
// camera 1's translation is the gauge (on its sphere). Both solve the same
// cost (Huber on each observation's pixel residual, scaled by sqrt of its
// confidence, Levenberg-Marquardt with Ceres' default step control, at most
// 50 iterations, function tolerance 1e-7, no camera tolerance). The Ceres
// baseline is DENSE_SCHUR with automatic derivatives, one parameter block per
// camera pose (angle-axis and translation; the gauge camera's translation on
// a SphereManifold), as this project's bundle adjustment was before
// (f679ed9). Counters: final_cost (the same cost on both sides), iterations,
// rot_err_deg (mean rotation error of the cameras against the truth).
#include <benchmark/benchmark.h>

#include <array>
#include <map>
#include <memory>
#include <random>

#include <ceres/ceres.h>
#include <ceres/product_manifold.h>
#include <ceres/rotation.h>

#include "tripose/calib/bundle_adjustment.h"
#include "tripose/calib/synthetic_scene.h"
#include "tripose/geometry/rotation.h"

namespace tripose {
namespace {

struct Fixture {
  BAProblem start;
  std::vector<Camera> truth;
  double loss_px = 0;
};

const Fixture& GetFixture(int64_t frames) {
  static std::map<int64_t, Fixture> cache;
  auto it = cache.find(frames);
  if (it != cache.end()) return it->second;
  SyntheticSceneOptions so;
  so.frames = frames;
  so.noise_px = 5.0;
  so.outlier_fraction = 0.04;
  so.seed = 21;
  const SyntheticScene scene = MakeSyntheticScene(so);
  Fixture fx;
  BAProblem& p = fx.start;
  p.cameras = scene.cameras;
  // World = camera 0.
  const Eigen::Matrix3d R0 = p.cameras[0].cam_from_world_R;
  const Eigen::Vector3d t0 = p.cameras[0].cam_from_world_t;
  for (Camera& c : p.cameras) {
    c.cam_from_world_t = c.cam_from_world_t - c.cam_from_world_R * R0.transpose() * t0;
    c.cam_from_world_R = c.cam_from_world_R * R0.transpose();
  }
  fx.truth = p.cameras;
  for (int64_t f = 0; f < frames; ++f)
    for (int j = 0; j < kNumJoints; ++j) {
      const Eigen::Vector3d X(scene.pose3d_world(f, j, 0), scene.pose3d_world(f, j, 1), scene.pose3d_world(f, j, 2));
      p.points.push_back(R0 * X + t0);
      for (size_t c = 0; c < p.cameras.size(); ++c) {
        BAObservation o;
        o.camera = static_cast<int>(c);
        o.point = static_cast<int64_t>(p.points.size()) - 1;
        o.kp2d_px = Eigen::Vector2d(scene.sequence.kp2d_px[c](f, j, 0), scene.sequence.kp2d_px[c](f, j, 1));
        o.weight = scene.sequence.kp2d_px[c](f, j, 2);
        if (std::isfinite(o.kp2d_px.x()) && o.weight > 0) p.observations.push_back(o);
      }
    }
  std::mt19937 rng(4);
  std::normal_distribution<double> g(0, 1);
  for (size_t c = 1; c < p.cameras.size(); ++c)
    p.cameras[c].cam_from_world_R =
        AngleAxisToRotation(0.01 * Eigen::Vector3d(g(rng), g(rng), g(rng))) * p.cameras[c].cam_from_world_R;
  for (Eigen::Vector3d& X : p.points) X += 0.02 * Eigen::Vector3d(g(rng), g(rng), g(rng));
  p.gauge_camera = 1;
  fx.loss_px = 2.5 * 5.0;
  return cache.emplace(frames, std::move(fx)).first->second;
}

double MeanRotationErrorDeg(const std::vector<Camera>& a, const std::vector<Camera>& b) {
  double e = 0;
  for (size_t c = 1; c < a.size(); ++c) e += RotationErrorDeg(a[c].cam_from_world_R, b[c].cam_from_world_R);
  return e / static_cast<double>(a.size() - 1);
}

void BM_BundleAdjustTripose(benchmark::State& state) {
  const Fixture& fx = GetFixture(state.range(0));
  BundleAdjustmentOptions o;
  o.threads = static_cast<int>(state.range(1));
  o.camera_tolerance = 0;
  o.loss_px = fx.loss_px;
  BundleAdjustmentSummary s;
  BAProblem p;
  for (auto _ : state) {
    state.PauseTiming();
    p = fx.start;
    state.ResumeTiming();
    s = BundleAdjust(o, &p);
    benchmark::DoNotOptimize(p.points.data());
  }
  state.counters["final_cost"] = s.final_cost;
  state.counters["iterations"] = s.iterations;
  state.counters["rot_err_deg"] = MeanRotationErrorDeg(p.cameras, fx.truth);
  state.SetItemsProcessed(state.iterations() * static_cast<int64_t>(fx.start.observations.size()));
}

// The baseline: the same cost in Ceres.
struct CeresReprojection {
  CeresReprojection(const Camera& c, const Eigen::Vector2d& obs, double sqrt_w)
      : fx(c.K(0, 0)), fy(c.K(1, 1)), skew(c.K(0, 1)), cx(c.K(0, 2)), cy(c.K(1, 2)), k1(c.dist[0]), k2(c.dist[1]),
        p1(c.dist[2]), p2(c.dist[3]), k3(c.dist[4]), u(obs.x()), v(obs.y()), sw(sqrt_w) {}
  template <typename T>
  bool operator()(const T* pose, const T* X, T* r) const {
    T p[3];
    ceres::AngleAxisRotatePoint(pose, X, p);
    p[0] += pose[3];
    p[1] += pose[4];
    p[2] += pose[5];
    const T z = p[2] > T(1e-6) ? p[2] : T(1e-6);
    const T x = p[0] / z, y = p[1] / z;
    const T r2 = x * x + y * y;
    const T radial = T(1) + r2 * (T(k1) + r2 * (T(k2) + r2 * T(k3)));
    const T xd = x * radial + T(2 * p1) * x * y + T(p2) * (r2 + T(2) * x * x);
    const T yd = y * radial + T(p1) * (r2 + T(2) * y * y) + T(2 * p2) * x * y;
    r[0] = T(sw) * (T(fx) * xd + T(skew) * yd + T(cx) - T(u));
    r[1] = T(sw) * (T(fy) * yd + T(cy) - T(v));
    return true;
  }
  double fx, fy, skew, cx, cy, k1, k2, p1, p2, k3, u, v, sw;
};

void BM_BundleAdjustCeres(benchmark::State& state) {
  const Fixture& fx = GetFixture(state.range(0));
  const int threads = static_cast<int>(state.range(1));
  ceres::Solver::Summary cs;
  std::vector<Camera> cams;
  for (auto _ : state) {
    state.PauseTiming();
    const BAProblem& p = fx.start;
    const int C = static_cast<int>(p.cameras.size());
    std::vector<std::array<double, 6>> pose(C);
    for (int c = 0; c < C; ++c) {
      const Eigen::Vector3d aa = RotationToAngleAxis(p.cameras[c].cam_from_world_R);
      for (int k = 0; k < 3; ++k) {
        pose[c][k] = aa[k];
        pose[c][3 + k] = p.cameras[c].cam_from_world_t[k];
      }
    }
    std::vector<std::array<double, 3>> pts(p.points.size());
    for (size_t i = 0; i < pts.size(); ++i)
      for (int k = 0; k < 3; ++k) pts[i][k] = p.points[i][k];
    state.ResumeTiming();
    ceres::HuberLoss loss(fx.loss_px);
    ceres::Problem::Options po;
    po.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
    ceres::Problem pb(po);
    for (const BAObservation& o : p.observations)
      pb.AddResidualBlock(new ceres::AutoDiffCostFunction<CeresReprojection, 2, 6, 3>(
                              new CeresReprojection(p.cameras[o.camera], o.kp2d_px, std::sqrt(o.weight))),
                          &loss, pose[o.camera].data(), pts[o.point].data());
    pb.SetParameterBlockConstant(pose[0].data());
    pb.SetManifold(pose[p.gauge_camera].data(),
                   new ceres::ProductManifold<ceres::EuclideanManifold<3>, ceres::SphereManifold<3>>());
    ceres::Solver::Options so;
    so.linear_solver_type = ceres::DENSE_SCHUR;
    auto ordering = std::make_shared<ceres::ParameterBlockOrdering>();
    for (auto& X : pts) ordering->AddElementToGroup(X.data(), 0);
    for (auto& c : pose) ordering->AddElementToGroup(c.data(), 1);
    so.linear_solver_ordering = ordering;
    so.max_num_iterations = 50;
    so.function_tolerance = 1e-7;
    so.num_threads = threads;
    so.logging_type = ceres::SILENT;
    ceres::Solve(so, &pb, &cs);
    state.PauseTiming();
    cams = p.cameras;
    for (int c = 0; c < C; ++c)
      cams[c].cam_from_world_R = AngleAxisToRotation(Eigen::Vector3d(pose[c][0], pose[c][1], pose[c][2]));
    state.ResumeTiming();
  }
  state.counters["final_cost"] = cs.final_cost;
  state.counters["iterations"] = static_cast<double>(cs.iterations.size()) - 1;
  state.counters["rot_err_deg"] = MeanRotationErrorDeg(cams, fx.truth);
  state.SetItemsProcessed(state.iterations() * static_cast<int64_t>(fx.start.observations.size()));
}

BENCHMARK(BM_BundleAdjustTripose)
    ->Args({2000, 1})
    ->Args({2000, 2})
    ->ArgNames({"frames", "threads"})
    ->UseRealTime()
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_BundleAdjustCeres)
    ->Args({2000, 1})
    ->Args({2000, 2})
    ->ArgNames({"frames", "threads"})
    ->UseRealTime()
    ->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace tripose

BENCHMARK_MAIN();
