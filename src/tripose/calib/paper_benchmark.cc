// Speed (and accuracy) of the per-frame paper method against OpenCV's
// per-frame path, of the DLT triangulation fast path, and of the pooled
// calibration + triangulation, on the calibration layer's synthetic scene
// (4 cameras on a ring, H36M-like intrinsics with distortion, exact 2D
// unless the name says otherwise). Run on one core:
//   build-calib/bench_calib_paper --benchmark_counters_tabular=true
// Counters: items_per_second = multi-view frames/s; rot_err_deg = mean
// relative-rotation error of the valid pairs against the truth;
// iters_per_pair = RANSAC samples per pair, capped_pairs = the share of pairs
// that hit the 1,000-sample cap. scripts/bench_paper_speed.sh tabulates the
// paper rows and times the end-to-end commands against a Python/OpenCV peer.
#include <benchmark/benchmark.h>

#include <cmath>
#include <map>

#include <opencv2/calib3d.hpp>

#include "tripose/calib/paper_method.h"
#include "tripose/calib/rig_triangulation.h"
#include "tripose/calib/scale.h"
#include "tripose/calib/self_calibration.h"
#include "tripose/calib/synthetic_scene.h"
#include "tripose/geometry/rotation.h"
#include "tripose/geometry/triangulation.h"

namespace tripose {
namespace {

struct Fixture {
  SyntheticScene scene;
  std::vector<NormalizedSequence> seqs;
};

const Fixture& GetFixture(int64_t frames, double noise_px) {
  static std::map<std::pair<int64_t, double>, Fixture> cache;
  auto it = cache.find({frames, noise_px});
  if (it != cache.end()) return it->second;
  SyntheticSceneOptions so;
  so.frames = frames;
  so.noise_px = noise_px;
  so.seed = 11;
  Fixture f;
  f.scene = MakeSyntheticScene(so);
  f.seqs = NormalizeSequences(f.scene.cameras, {f.scene.sequence});
  return cache.emplace(std::make_pair(frames, noise_px), std::move(f)).first->second;
}

Eigen::Matrix3d TrueRelative(const std::vector<Camera>& cams, int a, int b) {
  return cams[b].cam_from_world_R * cams[a].cam_from_world_R.transpose();
}

// tripose's paper method: every frame, all 6 pairs, Hartley-Sturm, bone scale.
void PaperMethodTripose(benchmark::State& state, bool batch) {
  const Fixture& fx = GetFixture(2000, state.range(0) / 10.0);
  const NormalizedSequence& seq = fx.seqs[0];
  PaperOptions o;
  o.ransac_batch = batch;
  PaperFrameSolver solver(fx.scene.cameras, o);
  PaperFrame out;
  int64_t f = 0, frames = 0, valid = 0, pairs = 0, iterations = 0, capped = 0;
  double err = 0;
  for (auto _ : state) {
    solver.Solve(seq.frame(f), static_cast<uint64_t>(f), &out);
    benchmark::DoNotOptimize(out.pose3d_ref.data());
    for (const PaperPair& p : out.pairs) {
      ++pairs;
      iterations += p.iterations;
      capped += p.iterations >= o.ransac_max_iterations;
      if (!p.valid) continue;
      ++valid;
      err += RotationErrorDeg(p.b_from_a_R, TrueRelative(fx.scene.cameras, p.cam_a, p.cam_b));
    }
    f = (f + 1) % seq.frames;
    ++frames;
  }
  state.SetItemsProcessed(frames);
  state.counters["rot_err_deg"] = valid ? err / valid : -1;
  state.counters["valid_pairs"] = pairs ? static_cast<double>(valid) / pairs : 0;
  state.counters["iters_per_pair"] = pairs ? static_cast<double>(iterations) / pairs : 0;
  state.counters["capped_pairs"] = pairs ? static_cast<double>(capped) / pairs : 0;
}
void BM_PaperMethodTripose(benchmark::State& state) { PaperMethodTripose(state, true); }
BENCHMARK(BM_PaperMethodTripose)->Arg(0)->Arg(20)->Arg(50)->ArgName("noise_px_x10");
// The same with RANSAC's minimal samples solved one by one (the path before
// the SIMD batch; the same samples and results), in the same process.
void BM_PaperMethodTriposeOneByOne(benchmark::State& state) { PaperMethodTripose(state, false); }
BENCHMARK(BM_PaperMethodTriposeOneByOne)->Arg(0)->Arg(20)->Arg(50)->ArgName("noise_px_x10");

// The same method through the product path (SolvePaperFrames, as
// `tripose calibrate --method paper` runs it): 2000 frames per iteration,
// frames spread over N threads; wall-clock frames/s.
void BM_PaperMethodTriposeThreads(benchmark::State& state) {
  const Fixture& fx = GetFixture(2000, 0.0);
  PaperOptions o;
  const int threads = static_cast<int>(state.range(0));
  int64_t frames = 0;
  for (auto _ : state) {
    const auto out = SolvePaperFrames(fx.scene.cameras, fx.seqs, o, threads);
    benchmark::DoNotOptimize(out.data());
    frames += fx.seqs[0].frames;
  }
  state.SetItemsProcessed(frames);
}
BENCHMARK(BM_PaperMethodTriposeThreads)
    ->Arg(1)
    ->Arg(2)
    ->ArgName("threads")
    ->UseRealTime()
    ->Unit(benchmark::kMillisecond);

// OpenCV's per-frame path on the same normalised points: findFundamentalMat
// (FM_RANSAC, 3/(f1+f2), 0.999) + recoverPose + correctMatches +
// triangulatePoints, then the same bone-length scaling.
void BM_PaperMethodOpenCV(benchmark::State& state) {
  const Fixture& fx = GetFixture(2000, state.range(0) / 10.0);
  const NormalizedSequence& seq = fx.seqs[0];
  const int C = seq.num_cameras;
  const std::vector<double>& prior = H36mMeanBoneLengths();
  int64_t f = 0, frames = 0, valid = 0, pairs = 0;
  double err = 0;
  const cv::Mat I = cv::Mat::eye(3, 3, CV_64F);
  for (auto _ : state) {
    for (int a = 0; a < C; ++a)
      for (int b = a + 1; b < C; ++b) {
        ++pairs;
        std::vector<cv::Point2d> pa(kNumJoints), pb(kNumJoints);
        for (int j = 0; j < kNumJoints; ++j) {
          pa[j] = cv::Point2d(seq.at(f, j, a).x, seq.at(f, j, a).y);
          pb[j] = cv::Point2d(seq.at(f, j, b).x, seq.at(f, j, b).y);
        }
        const double th = 3.0 / (fx.scene.cameras[a].MeanFocal() + fx.scene.cameras[b].MeanFocal());
        cv::Mat mask;
        cv::Mat F = cv::findFundamentalMat(pa, pb, cv::FM_RANSAC, th, 0.999, mask);
        if (F.rows != 3) continue;
        cv::Mat R, t;
        if (cv::recoverPose(F, pa, pb, I, R, t, mask) <= 0) continue;
        std::vector<cv::Point2d> ca, cb;
        cv::correctMatches(F, pa, pb, ca, cb);
        cv::Mat P1 = cv::Mat::eye(3, 4, CV_64F), P2(3, 4, CV_64F);
        R.copyTo(P2(cv::Rect(0, 0, 3, 3)));
        t.copyTo(P2(cv::Rect(3, 0, 1, 3)));
        cv::Mat X4;
        cv::triangulatePoints(P1, P2, ca, cb, X4);
        double X[3 * kNumJoints];
        for (int j = 0; j < kNumJoints; ++j)
          for (int k = 0; k < 3; ++k) X[3 * j + k] = X4.at<double>(k, j) / X4.at<double>(3, j);
        const double s = SkeletonScaleToPrior(X, prior);
        benchmark::DoNotOptimize(s);
        Eigen::Matrix3d Re;
        for (int r = 0; r < 3; ++r)
          for (int c = 0; c < 3; ++c) Re(r, c) = R.at<double>(r, c);
        ++valid;
        err += RotationErrorDeg(Re, TrueRelative(fx.scene.cameras, a, b));
      }
    f = (f + 1) % seq.frames;
    ++frames;
  }
  state.SetItemsProcessed(frames);
  state.counters["rot_err_deg"] = valid ? err / valid : -1;
  state.counters["valid_pairs"] = pairs ? static_cast<double>(valid) / pairs : 0;
}
BENCHMARK(BM_PaperMethodOpenCV)->Arg(0)->Arg(20)->Arg(50)->ArgName("noise_px_x10");

// The DLT fast path: 17 joints x 4 views per frame, weighted DLT only.
void BM_TriangulateDLT(benchmark::State& state) {
  const Fixture& fx = GetFixture(2000, 0.0);
  const NormalizedSequence& seq = fx.seqs[0];
  const int C = seq.num_cameras;
  std::vector<Eigen::Matrix<double, 3, 4>> P(C);
  for (int c = 0; c < C; ++c) {
    P[c].leftCols<3>() = fx.scene.cameras[c].cam_from_world_R;
    P[c].col(3) = fx.scene.cameras[c].cam_from_world_t;
  }
  Eigen::Vector2d x[32];
  double w[32];
  int64_t f = 0, frames = 0;
  for (auto _ : state) {
    for (int j = 0; j < kNumJoints; ++j) {
      for (int c = 0; c < C; ++c) {
        const NormalizedObs& o = seq.at(f, j, c);
        x[c] = Eigen::Vector2d(o.x, o.y);
        w[c] = o.w;
      }
      Eigen::Vector3d X;
      benchmark::DoNotOptimize(TriangulateDLT(P.data(), x, w, C, &X));
      benchmark::DoNotOptimize(X.data());
    }
    f = (f + 1) % seq.frames;
    ++frames;
  }
  state.SetItemsProcessed(frames);
}
BENCHMARK(BM_TriangulateDLT);

// The full default triangulation (DLT + Gauss-Newton + RANSAC over views).
void BM_TriangulateWithRig(benchmark::State& state) {
  const Fixture& fx = GetFixture(2000, 5.0);
  RigTriangulationOptions o;
  for (auto _ : state) {
    RigTriangulation t = TriangulateWithRig(fx.scene.cameras, fx.seqs[0], o);
    benchmark::DoNotOptimize(t.pose3d_world.data.data());
  }
  state.SetItemsProcessed(state.iterations() * fx.seqs[0].frames);
}
BENCHMARK(BM_TriangulateWithRig)->Unit(benchmark::kMillisecond);

// Pooled self-calibration + triangulation of N frames x 4 views (5 px noise,
// 2% outliers), one thread.
void BM_CalibrateAndTriangulate(benchmark::State& state) {
  SyntheticSceneOptions so;
  so.frames = state.range(0);
  so.noise_px = 5.0;
  so.outlier_fraction = 0.02;
  so.seed = 12;
  const SyntheticScene scene = MakeSyntheticScene(so);
  double err = 0;
  for (auto _ : state) {
    SelfCalibrationOptions o;
    const SelfCalibrationResult r = SelfCalibrate(scene.cameras, {scene.sequence}, o);
    const auto seqs = NormalizeSequences(r.cameras, {scene.sequence});
    RigTriangulation t = TriangulateWithRig(r.cameras, seqs[0], RigTriangulationOptions());
    benchmark::DoNotOptimize(t.pose3d_world.data.data());
    err = 0;
    int n = 0;
    for (int a = 0; a < 4; ++a)
      for (int b = a + 1; b < 4; ++b, ++n)
        err += RotationErrorDeg(r.cameras[b].cam_from_world_R * r.cameras[a].cam_from_world_R.transpose(),
                                TrueRelative(scene.cameras, a, b));
    err /= n;
  }
  state.SetItemsProcessed(state.iterations() * so.frames);
  state.counters["rot_err_deg"] = err;
}
BENCHMARK(BM_CalibrateAndTriangulate)->Arg(1000)->Arg(10000)->Unit(benchmark::kSecond)->Iterations(1);

}  // namespace
}  // namespace tripose

BENCHMARK_MAIN();
