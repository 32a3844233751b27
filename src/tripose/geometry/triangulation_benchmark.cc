// Triangulation throughput, one thread.
//
//   BM_DltFrames/V           the DLT fast path (TriangulateDLT over ViewObservation,
//                            built per joint from the rig and the keypoints): frames
//                            of V views x 17 joints. Target: >= 50,000 frames/s at V = 4.
//   BM_DltFramesArrays/V     the same through the separate-array overload.
//   BM_MultiViewFrames/V     the full robust path (DLT + Gauss-Newton + view RANSAC).
//   BM_OpenCvTriangulatePoints  baseline: cv::triangulatePoints on BM_DltFrames/2's
//                            frames (two views: all it supports; unweighted), 2x17
//                            points per call.
//   BM_OptimalTwoView / BM_OpenCvCorrectMatchesTriangulate: Hartley-Sturm two-view
//                            (ours) against cv::correctMatches + cv::triangulatePoints.
// Counters: frames_per_s (rate) and mean_err_mm against the true points.
// Data: a ring of V cameras (radius 4.5 m, focal 1150 px), 256 frames of 17
// points in a 1.2 x 1.2 x 1.8 m box, 1 px Gaussian noise, confidences in [0.5, 1].
#include <algorithm>
#include <random>
#include <vector>

#include <benchmark/benchmark.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>

#include "tripose/geometry/epipolar.h"
#include "tripose/geometry/test_scene.h"
#include "tripose/geometry/triangulation.h"

namespace tripose {
namespace {

constexpr int kFrames = 256;
constexpr int kJ = 17;

struct Dataset {
  std::vector<Camera> rig;
  std::vector<Eigen::Matrix<double, 3, 4>> P;  // per camera, normalised
  std::vector<Eigen::Vector3d> truth;          // frame * 17 + joint
  std::vector<Eigen::Vector2d> x;              // (frame * 17 + joint) * V + view, normalised
  std::vector<double> conf;                    // same indexing
  int views = 0;
};

// V views: the first V cameras of a ring of max(V, 4), so V = 2 is the
// 90-degree pair that the OpenCV baselines use.
const Dataset& GetDataset(int views) {
  static std::vector<Dataset> cache(17);
  Dataset& d = cache[views];
  if (d.views == views) return d;
  d.views = views;
  d.rig = testing_scene::RingRig(std::max(views, 4));
  d.rig.resize(views);
  for (const Camera& c : d.rig) d.P.push_back(testing_scene::NormalizedProjection(c));
  std::mt19937_64 rng(12345);
  std::normal_distribution<double> noise(0.0, 1.0);
  std::uniform_real_distribution<double> uc(0.5, 1.0);
  d.truth = testing_scene::RandomPoints(kFrames * kJ, &rng);
  for (const auto& X : d.truth)
    for (const Camera& c : d.rig) {
      d.x.push_back(c.PixelToNormalized(c.Project(X) + Eigen::Vector2d(noise(rng), noise(rng))));
      d.conf.push_back(uc(rng));
    }
  return d;
}

void Report(benchmark::State& state, int64_t frames, double err_sum, int64_t points) {
  state.counters["frames_per_s"] = benchmark::Counter(static_cast<double>(frames), benchmark::Counter::kIsRate);
  state.counters["mean_err_mm"] = points > 0 ? 1000.0 * err_sum / points : 0.0;
}

void BM_DltFrames(benchmark::State& state) {
  const int V = static_cast<int>(state.range(0));
  const Dataset& d = GetDataset(V);
  ViewObservation obs[16];
  for (int v = 0; v < V; ++v) obs[v].focal_px = d.rig[v].MeanFocal();
  int64_t frames = 0, points = 0;
  double err = 0;
  int f = 0;
  for (auto _ : state) {
    for (int j = 0; j < kJ; ++j) {
      const size_t base = (static_cast<size_t>(f) * kJ + j) * V;
      for (int v = 0; v < V; ++v) {
        obs[v].P = d.P[v];
        obs[v].x = d.x[base + v];
        obs[v].weight = d.conf[base + v];
      }
      Eigen::Vector3d X;
      if (TriangulateDLT(obs, V, &X)) {
        err += (X - d.truth[static_cast<size_t>(f) * kJ + j]).norm();
        ++points;
      }
      benchmark::DoNotOptimize(X);
    }
    ++frames;
    f = (f + 1) % kFrames;
  }
  Report(state, frames, err, points);
}
BENCHMARK(BM_DltFrames)->Arg(2)->Arg(4)->Arg(8);

void BM_DltFramesArrays(benchmark::State& state) {
  const int V = static_cast<int>(state.range(0));
  const Dataset& d = GetDataset(V);
  int64_t frames = 0, points = 0;
  double err = 0;
  int f = 0;
  for (auto _ : state) {
    for (int j = 0; j < kJ; ++j) {
      const size_t base = (static_cast<size_t>(f) * kJ + j) * V;
      Eigen::Vector3d X;
      if (TriangulateDLT(d.P.data(), d.x.data() + base, d.conf.data() + base, V, &X)) {
        err += (X - d.truth[static_cast<size_t>(f) * kJ + j]).norm();
        ++points;
      }
      benchmark::DoNotOptimize(X);
    }
    ++frames;
    f = (f + 1) % kFrames;
  }
  Report(state, frames, err, points);
}
BENCHMARK(BM_DltFramesArrays)->Arg(4);

void BM_MultiViewFrames(benchmark::State& state) {
  const int V = static_cast<int>(state.range(0));
  const Dataset& d = GetDataset(V);
  std::vector<ViewObservation> obs(V);
  for (int v = 0; v < V; ++v) obs[v].focal_px = d.rig[v].MeanFocal(), obs[v].P = d.P[v];
  const TriangulationOptions options;
  int64_t frames = 0, points = 0;
  double err = 0;
  int f = 0;
  for (auto _ : state) {
    for (int j = 0; j < kJ; ++j) {
      const size_t base = (static_cast<size_t>(f) * kJ + j) * V;
      for (int v = 0; v < V; ++v) {
        obs[v].x = d.x[base + v];
        obs[v].weight = d.conf[base + v];
      }
      const TriangulatedPoint r = TriangulateMultiView(obs, options);
      if (r.valid) {
        err += (r.point_in_world - d.truth[static_cast<size_t>(f) * kJ + j]).norm();
        ++points;
      }
      benchmark::DoNotOptimize(r);
    }
    ++frames;
    f = (f + 1) % kFrames;
  }
  Report(state, frames, err, points);
}
BENCHMARK(BM_MultiViewFrames)->Arg(4);

cv::Mat ToCv(const Eigen::Matrix<double, 3, 4>& P) {
  cv::Mat m(3, 4, CV_64F);
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 4; ++c) m.at<double>(r, c) = P(r, c);
  return m;
}

// Per frame 2 x 17 matrices of the two-view data set (BM_DltFrames/2's).
struct CvFrames {
  std::vector<cv::Mat> x1, x2;  // 2x17 CV_64F (triangulatePoints)
  std::vector<cv::Mat> c1, c2;  // 1x17 CV_64FC2 (correctMatches)
};
const CvFrames& GetCvFrames() {
  static CvFrames cf;
  if (!cf.x1.empty()) return cf;
  const Dataset& d = GetDataset(2);
  for (int f = 0; f < kFrames; ++f) {
    cv::Mat a(2, kJ, CV_64F), b(2, kJ, CV_64F), ca(1, kJ, CV_64FC2), cb(1, kJ, CV_64FC2);
    for (int j = 0; j < kJ; ++j) {
      const Eigen::Vector2d& p = d.x[(static_cast<size_t>(f) * kJ + j) * 2 + 0];
      const Eigen::Vector2d& q = d.x[(static_cast<size_t>(f) * kJ + j) * 2 + 1];
      a.at<double>(0, j) = p.x(), a.at<double>(1, j) = p.y();
      b.at<double>(0, j) = q.x(), b.at<double>(1, j) = q.y();
      ca.at<cv::Vec2d>(0, j) = cv::Vec2d(p.x(), p.y());
      cb.at<cv::Vec2d>(0, j) = cv::Vec2d(q.x(), q.y());
    }
    cf.x1.push_back(a), cf.x2.push_back(b), cf.c1.push_back(ca), cf.c2.push_back(cb);
  }
  return cf;
}

double CvFrameError(const cv::Mat& X4, const Dataset& d, int f) {
  double err = 0;
  for (int j = 0; j < kJ; ++j) {
    const Eigen::Vector3d X =
        Eigen::Vector3d(X4.at<double>(0, j), X4.at<double>(1, j), X4.at<double>(2, j)) / X4.at<double>(3, j);
    err += (X - d.truth[static_cast<size_t>(f) * kJ + j]).norm();
  }
  return err;
}

void BM_OpenCvTriangulatePoints(benchmark::State& state) {
  const Dataset& d = GetDataset(2);
  const CvFrames& cf = GetCvFrames();
  const cv::Mat P1 = ToCv(d.P[0]), P2 = ToCv(d.P[1]);
  cv::Mat X4;
  int64_t frames = 0, points = 0;
  double err = 0;
  int f = 0;
  for (auto _ : state) {
    cv::triangulatePoints(P1, P2, cf.x1[f], cf.x2[f], X4);
    benchmark::DoNotOptimize(X4.data);
    if (frames < kFrames) err += CvFrameError(X4, d, f), points += kJ;
    ++frames;
    f = (f + 1) % kFrames;
  }
  Report(state, frames, err, points);
}
BENCHMARK(BM_OpenCvTriangulatePoints);

void BM_OptimalTwoView(benchmark::State& state) {
  const Dataset& d = GetDataset(2);
  const Eigen::Matrix3d R = d.rig[1].cam_from_world_R * d.rig[0].cam_from_world_R.transpose();
  const Eigen::Vector3d t = d.rig[1].cam_from_world_t - R * d.rig[0].cam_from_world_t;
  const Eigen::Matrix3d R0t = d.rig[0].cam_from_world_R.transpose();
  const Eigen::Vector3d c0 = d.rig[0].CenterInWorld();
  int64_t frames = 0, points = 0;
  double err = 0;
  int f = 0;
  for (auto _ : state) {
    const OptimalTriangulator tri(R, t);  // per frame, as a per-frame pose would need
    for (int j = 0; j < kJ; ++j) {
      const size_t base = (static_cast<size_t>(f) * kJ + j) * 2;
      Eigen::Vector3d Xc;
      if (tri.Triangulate(d.x[base], d.x[base + 1], &Xc) && frames < kFrames) {
        err += (R0t * Xc + c0 - d.truth[static_cast<size_t>(f) * kJ + j]).norm();
        ++points;
      }
      benchmark::DoNotOptimize(Xc);
    }
    ++frames;
    f = (f + 1) % kFrames;
  }
  Report(state, frames, err, points);
}
BENCHMARK(BM_OptimalTwoView);

void BM_OpenCvCorrectMatchesTriangulate(benchmark::State& state) {
  const Dataset& d = GetDataset(2);
  const CvFrames& cf = GetCvFrames();
  const Eigen::Matrix3d R = d.rig[1].cam_from_world_R * d.rig[0].cam_from_world_R.transpose();
  const Eigen::Vector3d t = d.rig[1].cam_from_world_t - R * d.rig[0].cam_from_world_t;
  const Eigen::Matrix3d E = EssentialFromPose(R, t);
  cv::Mat Ecv(3, 3, CV_64F);
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) Ecv.at<double>(r, c) = E(r, c);
  const cv::Mat P1 = ToCv(d.P[0]), P2 = ToCv(d.P[1]);
  cv::Mat n1, n2, X4;
  int64_t frames = 0, points = 0;
  double err = 0;
  int f = 0;
  for (auto _ : state) {
    cv::correctMatches(Ecv, cf.c1[f], cf.c2[f], n1, n2);
    cv::triangulatePoints(P1, P2, n1, n2, X4);
    benchmark::DoNotOptimize(X4.data);
    if (frames < kFrames) err += CvFrameError(X4, d, f), points += kJ;
    ++frames;
    f = (f + 1) % kFrames;
  }
  Report(state, frames, err, points);
}
BENCHMARK(BM_OpenCvCorrectMatchesTriangulate);

}  // namespace
}  // namespace tripose

BENCHMARK_MAIN();
