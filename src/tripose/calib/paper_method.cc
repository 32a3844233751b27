#include "tripose/calib/paper_method.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <thread>

#include "tripose/calib/fast_triangulation.h"
#include "tripose/calib/scale.h"
#include "tripose/calib/parallel.h"
#include "tripose/core/error.h"
#include "tripose/core/statistics.h"
#include "tripose/geometry/epipolar.h"
#include "tripose/geometry/epipolar_estimator.h"
#include "tripose/geometry/ransac.h"
#include "tripose/geometry/rotation.h"
#include "tripose/geometry/triangulation.h"

namespace tripose {

void PaperOptions::Check() const {
  view_filter.Check();
  TRIPOSE_CHECK(std::isfinite(ransac_threshold_px) && ransac_threshold_px > 0,
                "PaperOptions.ransac_threshold_px: expected a positive value, got " << ransac_threshold_px);
  TRIPOSE_CHECK(ransac_confidence > 0 && ransac_confidence < 1,
                "PaperOptions.ransac_confidence: expected a value in (0, 1), got " << ransac_confidence);
  TRIPOSE_CHECK(ransac_max_iterations >= 1,
                "PaperOptions.ransac_max_iterations: expected >= 1, got " << ransac_max_iterations);
  TRIPOSE_CHECK(min_inliers >= 8 && min_inliers <= kNumJoints,
                "PaperOptions.min_inliers: expected 8.." << kNumJoints << ", got " << min_inliers);
  TRIPOSE_CHECK(
      bone_lengths_m.empty() || bone_lengths_m.size() == H36mBones().size(),
      "PaperOptions.bone_lengths_m: expected " << H36mBones().size() << " values, got " << bone_lengths_m.size());
}

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// F from at most 17 normalised correspondences: minimal 8-point samples,
// unweighted, no refit inside RANSAC (one refit after it, below, as OpenCV's
// findFundamentalMat does after its RANSAC loop).
EpipolarEstimatorOptions PaperEstimatorOptions() {
  EpipolarEstimatorOptions o;
  o.essential = false;
  o.refit = EpipolarRefit::kLinear;
  return o;
}

}  // namespace

bool SolvePaperPair(const Eigen::Vector2d* xa, const Eigen::Vector2d* xb, const int* joint_ids, int n, double threshold,
                    const PaperOptions& options, const std::vector<double>& prior, uint64_t seed, PaperPair* pair) {
  pair->valid = false;
  pair->num_inliers = 0;
  pair->iterations = 0;
  pair->scale = 0;
  pair->pose3d_a.setConstant(kNaN);
  if (n < 8) return false;

  // 1. F by RANSAC (normalised coordinates).
  RansacOptions ro;
  ro.threshold = threshold;
  ro.confidence = options.ransac_confidence;
  ro.min_iterations = 1;
  ro.max_iterations = options.ransac_max_iterations;
  ro.seed = seed;
  ro.refine = false;  // one refit below, as OpenCV's findFundamentalMat
  ro.local_optimization = false;
  const EpipolarEstimator<8> est(xa, xb, nullptr, n, PaperEstimatorOptions());
  Eigen::Matrix3d F;
  RansacStats stats = Ransac(est, ro, &F);
  pair->iterations = stats.iterations;
  if (!stats.success) return false;
  {
    int inl[kNumJoints];
    int m = 0;
    for (int i = 0; i < n; ++i)
      if (stats.inlier_mask[i]) inl[m++] = i;
    Eigen::Matrix3d Fr;
    if (m > 8 && EightPointSolve(xa, xb, nullptr, inl, m, false, &Fr)) {
      const double th2 = threshold * threshold;
      double score_old = 0, score_new = 0;
      est.Score(F, th2, &score_old);
      est.Score(Fr, th2, &score_new);
      if (score_new <= score_old) {
        F = Fr;
        for (int i = 0; i < n; ++i) stats.inlier_mask[i] = est.IsInlier(F, i, th2);
      }
    }
  }
  int num_inliers = 0;
  for (int i = 0; i < n; ++i) num_inliers += stats.inlier_mask[i];
  pair->num_inliers = num_inliers;
  if (num_inliers < options.min_inliers) return false;

  // 2. E: on normalised coordinates F is E up to the projection onto the
  // essential manifold, E = U diag(s, s, 0) V^T with F's own U and V. The
  // four (R, t) below depend only on U and V, so they are decomposed from F
  // directly, with one SVD instead of two.
  // 3. Four solutions, cheirality on the inliers (false for a non-finite F).
  RelativePose pose;
  if (!RecoverPoseFromEssential(F, xa, xb, n, stats.inlier_mask.data(), &pose)) return false;
  const Eigen::Matrix3d& R = pose.R;
  const Eigen::Vector3d& t = pose.t;

  // 4. Hartley-Sturm triangulation of every joint (inliers and not: the
  // frame's pose needs all of them), unit baseline, camera a's frame.
  Eigen::Matrix<double, 3, kNumJoints> X;
  X.setConstant(kNaN);
  const FastOptimalTriangulator tri(R, t);
  for (int i = 0; i < n; ++i) {
    Eigen::Vector3d p;
    tri.Triangulate(xa[i], xb[i], &p);
    X.col(joint_ids[i]) = p;
  }

  // 5. Scale to the bone-length prior.
  const double s = SkeletonScaleToPrior(X.data(), prior);
  if (!(s > 0) || !std::isfinite(s)) return false;
  pair->b_from_a_R = R;
  pair->b_from_a_t = s * t;
  pair->scale = s;
  pair->pose3d_a = s * X;
  pair->valid = true;
  return true;
}

PaperFrameSolver::PaperFrameSolver(const std::vector<Camera>& cameras, const PaperOptions& options)
    : options_(options) {
  options_.Check();
  for (const Camera& c : cameras) focal_px_.push_back(c.MeanFocal());
  prior_ = options_.bone_lengths_m.empty() ? H36mMeanBoneLengths() : options_.bone_lengths_m;
}

void PaperFrameSolver::Solve(const NormalizedObs* frame, uint64_t frame_seed, PaperFrame* out) const {
  const int C = num_cameras();
  out->view_passes.assign(C, 0);
  out->pairs.clear();
  out->reference_camera = -1;
  out->pairs_used = 0;
  out->pose3d_ref.setConstant(kNaN);
  for (int c = 0; c < C; ++c) {
    if (options_.use_view_filter) {
      out->view_passes[c] = PassesViewFilter(frame, c, C, options_.view_filter);
    } else {
      int present = 0;
      for (int j = 0; j < kNumJoints; ++j) present += frame[j * C + c].w > 0;
      out->view_passes[c] = present >= 8;
    }
  }
  Eigen::Vector2d xa[kNumJoints], xb[kNumJoints];
  int ids[kNumJoints];
  for (int a = 0; a < C; ++a) {
    if (!out->view_passes[a]) continue;
    for (int b = a + 1; b < C; ++b) {
      if (!out->view_passes[b]) continue;
      int n = 0;
      for (int j = 0; j < kNumJoints; ++j) {
        const NormalizedObs& oa = frame[j * C + a];
        const NormalizedObs& ob = frame[j * C + b];
        if (oa.w <= 0 || ob.w <= 0) continue;
        xa[n] = Eigen::Vector2d(oa.x, oa.y);
        xb[n] = Eigen::Vector2d(ob.x, ob.y);
        ids[n++] = j;
      }
      out->pairs.emplace_back();
      PaperPair& p = out->pairs.back();
      p.cam_a = a;
      p.cam_b = b;
      const double threshold = options_.ransac_threshold_px / (focal_px_[a] + focal_px_[b]);
      const uint64_t seed =
          options_.seed ^ (frame_seed * 0x9E3779B97F4A7C15ull) ^ (static_cast<uint64_t>(a * C + b) << 48);
      SolvePaperPair(xa, xb, ids, n, threshold, options_, prior_, seed, &p);
      if (p.valid && out->reference_camera < 0) out->reference_camera = a;
    }
  }
  if (out->reference_camera < 0) return;
  Eigen::Matrix<double, 3, kNumJoints> sum = Eigen::Matrix<double, 3, kNumJoints>::Zero();
  int count[kNumJoints] = {0};
  for (const PaperPair& p : out->pairs) {
    if (!p.valid || p.cam_a != out->reference_camera) continue;
    ++out->pairs_used;
    for (int j = 0; j < kNumJoints; ++j)
      if (p.pose3d_a.col(j).allFinite()) {
        sum.col(j) += p.pose3d_a.col(j);
        ++count[j];
      }
  }
  for (int j = 0; j < kNumJoints; ++j)
    if (count[j] > 0) out->pose3d_ref.col(j) = sum.col(j) / count[j];
}

std::vector<std::vector<PaperFrame>> SolvePaperFrames(const std::vector<Camera>& cameras,
                                                      const std::vector<NormalizedSequence>& sequences,
                                                      const PaperOptions& options, int threads) {
  options.Check();
  std::vector<std::vector<PaperFrame>> out(sequences.size());
  std::vector<std::pair<int, int64_t>> work;
  for (size_t s = 0; s < sequences.size(); ++s) {
    TRIPOSE_CHECK(sequences[s].num_cameras == static_cast<int>(cameras.size()),
                  "SolvePaperFrames: sequence '" << sequences[s].name << "' has " << sequences[s].num_cameras
                                                 << " cameras, the rig " << cameras.size());
    out[s].resize(static_cast<size_t>(sequences[s].frames));
  }
  int64_t total = 0;
  for (const auto& s : sequences) total += s.frames;
  const int nt = std::max(1, std::min<int>(threads, static_cast<int>(std::max<int64_t>(1, total / 64))));
  auto worker = [&](int tid) {
    PaperFrameSolver solver(cameras, options);
    int64_t global = 0;
    for (size_t s = 0; s < sequences.size(); ++s)
      for (int64_t f = 0; f < sequences[s].frames; ++f, ++global)
        if (global % nt == tid) solver.Solve(sequences[s].frame(f), static_cast<uint64_t>(global), &out[s][f]);
  };
  // One chunk per thread (the chunks and so the results do not depend on
  // scheduling); an exception in a worker is rethrown here.
  ParallelFor(nt, nt, [&](int64_t tid) { worker(static_cast<int>(tid)); });
  return out;
}

std::vector<PaperPairAggregate> AggregatePaperPairs(int num_cameras,
                                                    const std::vector<std::vector<PaperFrame>>& frames) {
  std::vector<PaperPairAggregate> out;
  std::vector<std::vector<const PaperPair*>> by_pair(num_cameras * num_cameras);
  for (const auto& seq : frames)
    for (const PaperFrame& fr : seq)
      for (const PaperPair& p : fr.pairs)
        if (p.valid) by_pair[p.cam_a * num_cameras + p.cam_b].push_back(&p);
  for (int a = 0; a < num_cameras; ++a)
    for (int b = a + 1; b < num_cameras; ++b) {
      const auto& list = by_pair[a * num_cameras + b];
      PaperPairAggregate agg;
      agg.cam_a = a;
      agg.cam_b = b;
      agg.frames_valid = static_cast<int64_t>(list.size());
      if (!list.empty()) {
        Eigen::Matrix3d sum = Eigen::Matrix3d::Zero();
        for (const PaperPair* p : list) sum += p->b_from_a_R;
        Eigen::Matrix3d mean = ProjectToRotation(sum);
        std::vector<double> dev(list.size());
        for (size_t i = 0; i < list.size(); ++i) dev[i] = RotationErrorDeg(mean, list[i]->b_from_a_R);
        const double med = Median(dev);
        const double keep = std::max(2.0, 3.0 * med);
        sum.setZero();
        std::vector<double> tx, ty, tz;
        for (size_t i = 0; i < list.size(); ++i) {
          if (!(dev[i] <= keep)) continue;
          sum += list[i]->b_from_a_R;
          tx.push_back(list[i]->b_from_a_t.x());
          ty.push_back(list[i]->b_from_a_t.y());
          tz.push_back(list[i]->b_from_a_t.z());
        }
        if (!tx.empty()) mean = ProjectToRotation(sum);
        auto median = [](const std::vector<double>& v) { return v.empty() ? 0.0 : Median(v); };
        agg.b_from_a_R = mean;
        agg.b_from_a_t = Eigen::Vector3d(median(tx), median(ty), median(tz));
        for (size_t i = 0; i < list.size(); ++i) dev[i] = RotationErrorDeg(mean, list[i]->b_from_a_R);
        agg.rotation_spread_deg = median(dev);
      }
      out.push_back(agg);
    }
  return out;
}

RigTriangulation PaperTriangulation(const std::vector<Camera>& rig, const std::vector<PaperFrame>& frames,
                                    const NormalizedSequence& sequence) {
  const int C = sequence.num_cameras;
  TRIPOSE_CHECK(static_cast<int>(rig.size()) == C,
                "PaperTriangulation: the rig has " << rig.size() << " cameras, the sequence " << C);
  TRIPOSE_CHECK(static_cast<int64_t>(frames.size()) == sequence.frames,
                "PaperTriangulation: " << frames.size() << " frame results for " << sequence.frames << " frames");
  RigTriangulation out;
  const int64_t F = sequence.frames;
  const float nanf = std::numeric_limits<float>::quiet_NaN();
  out.pose3d_world = JointArray(F, kNumJoints, 3, nanf);
  out.quality_px.assign(static_cast<size_t>(F) * kNumJoints, nanf);
  out.views_used.assign(static_cast<size_t>(F) * kNumJoints, 0);
  int64_t offered = 0;
  for (int64_t f = 0; f < F; ++f) {
    const PaperFrame& fr = frames[f];
    for (int j = 0; j < kNumJoints; ++j)
      for (int c = 0; c < C; ++c) offered += sequence.at(f, j, c).w > 0;
    const int r = fr.reference_camera;
    if (r < 0) continue;
    const Camera& cr = rig[r];
    for (int j = 0; j < kNumJoints; ++j) {
      const Eigen::Vector3d Xr = fr.pose3d_ref.col(j);
      if (!Xr.allFinite()) continue;
      const Eigen::Vector3d Xw = cr.cam_from_world_R.transpose() * (Xr - cr.cam_from_world_t);
      float* p = out.pose3d_world.at(f, j);
      for (int k = 0; k < 3; ++k) p[k] = static_cast<float>(Xw[k]);
      // Reprojection into the reference view and the views of the pairs used,
      // with the frame's own relative poses.
      double err = 0;
      int views = 0;
      auto add = [&](int cam, const Eigen::Vector3d& Xc) {
        const NormalizedObs& o = sequence.at(f, j, cam);
        if (o.w <= 0 || !(Xc.z() > 0)) return;
        const Eigen::Vector2d d(Xc.x() / Xc.z() - o.x, Xc.y() / Xc.z() - o.y);
        err += d.norm() * rig[cam].MeanFocal();
        ++views;
      };
      add(r, Xr);
      for (const PaperPair& pp : fr.pairs)
        if (pp.valid && pp.cam_a == r) add(pp.cam_b, pp.b_from_a_R * Xr + pp.b_from_a_t);
      const size_t idx = static_cast<size_t>(f) * kNumJoints + j;
      out.views_used[idx] = static_cast<uint8_t>(1 + fr.pairs_used);
      out.quality_px[idx] = views > 0 ? static_cast<float>(err / views) : nanf;
    }
  }
  out.stats = ComputeTriangulationStats(out.pose3d_world, out.quality_px, out.views_used, C, offered);
  out.stats.method = "paper";
  return out;
}

}  // namespace tripose
