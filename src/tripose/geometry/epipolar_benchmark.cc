// Epipolar estimation costs, one thread (components of the calibration).
//
//   BM_EightPoint/N          normalised 8-point on N exact correspondences.
//   BM_FundamentalRansacFrame  one frame of one pair as the paper method does
//                            it: 17 correspondences, 8-point RANSAC with the
//                            Sampson threshold 3/(f1+f2) (normalised), noise 0.
//   BM_EssentialRansacPooled/N  pooled correspondences of a pair (1 px noise,
//                            10% outliers) with the 5-dof refinement;
//                            rot_err_deg counter against the truth.
//   BM_OpenCvFindFundamentalMat  baseline for the per-frame step:
//                            cv::findFundamentalMat(FM_RANSAC) on the same 17 points.
//   BM_RefitNullVector/path/noise  the refit's least-squares null vector
//                            (the smallest eigenvector of the 9x9 normal
//                            matrix) of 9-17 points in a body-sized box at
//                            0/2/5 px, 256 matrices in turn: path 0 inverse
//                            iteration (with the eigensolver fallback), 1 the
//                            full eigendecomposition alone (the baseline);
//                            fallbacks counter for path 0.
#include <random>
#include <vector>

#include <benchmark/benchmark.h>
#include <opencv2/calib3d.hpp>

#include "tripose/geometry/epipolar.h"
#include "tripose/geometry/rotation.h"
#include "tripose/geometry/smallest_eigenvector.h"
#include "tripose/geometry/test_scene.h"

namespace tripose {
namespace {

struct PairData {
  Camera c1, c2;
  Eigen::Matrix3d R;
  Eigen::Vector3d t;
  std::vector<Eigen::Vector2d> n1, n2;
};

PairData MakePair(int n, double noise_px, double outliers, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> noise(0.0, noise_px > 0 ? noise_px : 1.0);
  std::uniform_real_distribution<double> u(0, 1), uo(-0.15, 0.15);
  const auto rig = testing_scene::RingRig(4);
  PairData d;
  d.c1 = rig[0];
  d.c2 = rig[1];
  d.R = d.c2.cam_from_world_R * d.c1.cam_from_world_R.transpose();
  d.t = d.c2.cam_from_world_t - d.R * d.c1.cam_from_world_t;
  for (const auto& X : testing_scene::RandomPoints(n, &rng)) {
    Eigen::Vector2d p1 = d.c1.Project(X), p2 = d.c2.Project(X);
    if (noise_px > 0) p1 += Eigen::Vector2d(noise(rng), noise(rng)), p2 += Eigen::Vector2d(noise(rng), noise(rng));
    d.n1.push_back(d.c1.PixelToNormalized(p1));
    d.n2.push_back(u(rng) < outliers ? Eigen::Vector2d(uo(rng), uo(rng)) : d.c2.PixelToNormalized(p2));
  }
  return d;
}

void BM_EightPoint(benchmark::State& state) {
  const PairData d = MakePair(static_cast<int>(state.range(0)), 0.0, 0.0, 1);
  Eigen::Matrix3d F;
  for (auto _ : state) {
    benchmark::DoNotOptimize(EightPointFundamental(d.n1, d.n2, &F));
    benchmark::DoNotOptimize(F);
  }
  state.counters["calls_per_s"] =
      benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_EightPoint)->Arg(8)->Arg(17)->Arg(1000);

void BM_FundamentalRansacFrame(benchmark::State& state) {
  const PairData d = MakePair(17, 0.0, 0.0, 2);
  RansacOptions opt;
  opt.threshold = 3.0 / (d.c1.MeanFocal() + d.c2.MeanFocal());
  opt.confidence = 0.999;
  int64_t ok = 0;
  for (auto _ : state) {
    const FundamentalRansacResult r = FundamentalRansac(d.n1, d.n2, opt);
    ok += r.stats.success;
    benchmark::DoNotOptimize(r.F);
  }
  state.counters["calls_per_s"] =
      benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
  state.counters["success"] = static_cast<double>(ok) / state.iterations();
}
BENCHMARK(BM_FundamentalRansacFrame);

void BM_OpenCvFindFundamentalMat(benchmark::State& state) {
  const PairData d = MakePair(17, 0.0, 0.0, 2);
  std::vector<cv::Point2d> p1, p2;
  for (size_t i = 0; i < d.n1.size(); ++i)
    p1.emplace_back(d.n1[i].x(), d.n1[i].y()), p2.emplace_back(d.n2[i].x(), d.n2[i].y());
  const double th = 3.0 / (d.c1.MeanFocal() + d.c2.MeanFocal());
  for (auto _ : state) {
    cv::Mat F = cv::findFundamentalMat(p1, p2, cv::FM_RANSAC, th, 0.999);
    benchmark::DoNotOptimize(F.data);
  }
  state.counters["calls_per_s"] =
      benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_OpenCvFindFundamentalMat);

void BM_RefitNullVector(benchmark::State& state) {
  const bool eigensolver = state.range(0) == 1;
  const double noise = static_cast<double>(state.range(1));
  std::vector<Eigen::Matrix<double, 9, 9>> Ms;
  for (int k = 0; k < 256; ++k)
    Ms.push_back(testing_scene::HartleyNormalMatrix(9 + k % 9, noise, {0.25, 0.6, 0.25}, 77 + k));
  Eigen::Matrix<double, 9, 1> v;
  size_t k = 0;
  int64_t calls = 0, fallbacks = 0;
  for (auto _ : state) {
    bool used = true;
    if (eigensolver)
      benchmark::DoNotOptimize(epipolar_internal::SmallestEigenvector9ByEigensolver(Ms[k], &v));
    else
      benchmark::DoNotOptimize(epipolar_internal::SmallestEigenvector9(Ms[k], &v, &used));
    benchmark::DoNotOptimize(v);
    fallbacks += used;
    ++calls;
    k = (k + 1) % Ms.size();
  }
  state.counters["fallbacks"] = calls ? static_cast<double>(fallbacks) / calls : 0;
}
BENCHMARK(BM_RefitNullVector)->ArgsProduct({{0, 1}, {0, 2, 5}})->ArgNames({"eigensolver", "noise_px"});

void BM_EssentialRansacPooled(benchmark::State& state) {
  const PairData d = MakePair(static_cast<int>(state.range(0)), 1.0, 0.1, 3);
  RansacOptions opt;
  opt.threshold = 3.0 / (d.c1.MeanFocal() + d.c2.MeanFocal());
  double rot = 0;
  for (auto _ : state) {
    const EssentialRansacResult r = EssentialRansac(d.n1, d.n2, opt);
    rot = RotationErrorDeg(r.pose.R, d.R);
    benchmark::DoNotOptimize(r.E);
  }
  state.counters["rot_err_deg"] = rot;
}
BENCHMARK(BM_EssentialRansacPooled)->Arg(1000)->Arg(10000)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace tripose

BENCHMARK_MAIN();
