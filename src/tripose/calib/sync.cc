#include "tripose/calib/sync.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <iomanip>
#include <limits>
#include <sstream>

#include <Eigen/Dense>

#include "tripose/calib/parallel.h"
#include "tripose/core/error.h"
#include "tripose/geometry/epipolar.h"
#include "tripose/geometry/ransac.h"

namespace tripose {

void SyncOptions::Check() const {
  TRIPOSE_CHECK(std::isfinite(max_offset_s) && max_offset_s >= 0,
                "SyncOptions.max_offset_s: expected >= 0 seconds, got " << max_offset_s);
  TRIPOSE_CHECK(std::isfinite(fps) && fps > 0, "SyncOptions.fps: expected > 0 Hz, got " << fps);
  TRIPOSE_CHECK(max_frames >= 10, "SyncOptions.max_frames: expected >= 10, got " << max_frames);
  TRIPOSE_CHECK(ransac_iterations >= 10, "SyncOptions.ransac_iterations: expected >= 10, got " << ransac_iterations);
  TRIPOSE_CHECK(std::isfinite(sampson_threshold_px) && sampson_threshold_px > 0,
                "SyncOptions.sampson_threshold_px: expected > 0, got " << sampson_threshold_px);
  TRIPOSE_CHECK(min_confidence >= 0 && min_confidence <= 1,
                "SyncOptions.min_confidence: expected 0..1, got " << min_confidence);
  TRIPOSE_CHECK(min_contrast > 0 && min_contrast < 1, "SyncOptions.min_contrast: expected (0, 1), got " << min_contrast);
  TRIPOSE_CHECK(std::isfinite(min_gap) && min_gap >= 0 && min_gap < 1,
                "SyncOptions.min_gap: expected [0, 1), got " << min_gap);
  TRIPOSE_CHECK(min_correspondences >= 16,
                "SyncOptions.min_correspondences: expected >= 16, got " << min_correspondences);
  TRIPOSE_CHECK(threads >= 1, "SyncOptions.threads: expected >= 1, got " << threads);
}

bool SyncResult::AnyOffset() const {
  for (double o : offset_frames)
    if (std::abs(o) > 1e-9) return true;
  return false;
}

std::string SyncResult::BriefReport() const {
  std::ostringstream os;
  os << "time offsets (frames, against camera 0; search +-" << max_shift << (subframe ? ", sub-frame" : "") << "):";
  for (size_t c = 0; c < offset_frames.size(); ++c) {
    os << " " << std::fixed << std::setprecision(subframe ? 2 : 0) << offset_frames[c];
    if (c < determined.size() && !determined[c]) os << " (not measured)";
  }
  os << std::defaultfloat << ", " << seconds << " s";
  return os.str();
}

Json SyncResult::ToJson(const std::vector<Camera>& cameras) const {
  Json j;
  Json off = Json::object();
  for (size_t c = 0; c < offset_frames.size() && c < cameras.size(); ++c) off[cameras[c].name] = offset_frames[c];
  j["offset_frames"] = off;
  Json det = Json::object();
  for (size_t c = 0; c < determined.size() && c < cameras.size(); ++c) det[cameras[c].name] = determined[c] != 0;
  j["measured"] = det;
  j["search_frames"] = max_shift;
  j["subframe"] = subframe;
  Json pj = Json::array();
  for (const SyncPair& p : pairs) {
    Json e = {{"cameras", {p.cam_a, p.cam_b}}, {"valid", p.valid}, {"shift", p.shift},
              {"cost", p.cost},                {"contrast", p.contrast}, {"correspondences", p.correspondences}};
    if (!p.failure.empty()) e["failure"] = p.failure;
    pj.push_back(e);
  }
  j["pairs"] = pj;
  j["seconds"] = seconds;
  return j;
}

namespace {

// Correspondences of (a at f, b at f + shift) over up to max_frames frames
// evenly spread over the sequences' overlaps.
void ShiftedCorrespondences(const std::vector<NormalizedSequence>& seqs, int a, int b, int shift, int max_frames,
                            double min_conf, std::vector<Eigen::Vector2d>* xa, std::vector<Eigen::Vector2d>* xb,
                            std::vector<double>* w) {
  xa->clear();
  xb->clear();
  w->clear();
  std::vector<std::pair<size_t, int64_t>> frames;
  for (size_t s = 0; s < seqs.size(); ++s) {
    const int64_t lo = std::max<int64_t>(0, -shift), hi = std::min<int64_t>(seqs[s].frames, seqs[s].frames - shift);
    for (int64_t f = lo; f < hi; ++f) frames.emplace_back(s, f);
  }
  const int64_t n = static_cast<int64_t>(frames.size());
  const int64_t take = std::min<int64_t>(n, max_frames);
  for (int64_t i = 0; i < take; ++i) {
    const auto& [s, f] = frames[static_cast<size_t>(take == n ? i : (i * n) / take)];
    for (int j = 0; j < kNumJoints; ++j) {
      const NormalizedObs& oa = seqs[s].at(f, j, a);
      const NormalizedObs& ob = seqs[s].at(f + shift, j, b);
      if (!(oa.w > 0) || !(ob.w > 0) || oa.w < min_conf || ob.w < min_conf) continue;
      xa->emplace_back(oa.x, oa.y);
      xb->emplace_back(ob.x, ob.y);
      w->push_back(std::min(oa.w, ob.w));
    }
  }
}

// The normalised MSAC cost of E on the shifted correspondences (NaN: too few).
double ModelCost(const std::vector<NormalizedSequence>& seqs, int a, int b, int shift, int max_frames,
                 const Eigen::Matrix3d& E, double threshold, double min_conf, int min_corr) {
  std::vector<Eigen::Vector2d> xa, xb;
  std::vector<double> w;
  ShiftedCorrespondences(seqs, a, b, shift, max_frames, min_conf, &xa, &xb, &w);
  if (static_cast<int>(xa.size()) < min_corr) return std::numeric_limits<double>::quiet_NaN();
  const double th2 = threshold * threshold;
  double sum = 0, wsum = 0;
  for (size_t i = 0; i < xa.size(); ++i) {
    const double e2 = SampsonErrorSq(E, xa[i], xb[i]);
    sum += w[i] * (std::isfinite(e2) ? std::min(e2, th2) : th2);
    wsum += w[i];
  }
  return wsum > 0 ? sum / (wsum * th2) : std::numeric_limits<double>::quiet_NaN();
}

// The normalised MSAC cost of the best essential matrix (NaN: too few).
double ShiftCost(const std::vector<NormalizedSequence>& seqs, int a, int b, int shift, int max_frames,
                 int iterations, double threshold, double min_conf, int min_corr, int64_t* count,
                 Eigen::Matrix3d* model = nullptr) {
  std::vector<Eigen::Vector2d> xa, xb;
  std::vector<double> w;
  ShiftedCorrespondences(seqs, a, b, shift, max_frames, min_conf, &xa, &xb, &w);
  if (count) *count = static_cast<int64_t>(xa.size());
  if (static_cast<int>(xa.size()) < min_corr) return std::numeric_limits<double>::quiet_NaN();
  RansacOptions ro;
  ro.threshold = threshold;
  ro.min_iterations = iterations;  // the same effort at every shift: the costs compare
  ro.max_iterations = iterations;
  ro.confidence = 0.999999;
  ro.seed = 11;
  const EssentialRansacResult e = EssentialRansac(xa, xb, ro, &w, /*refine_pose=*/false);
  double wsum = 0;
  for (double v : w) wsum += v;
  if (!e.stats.success || !(wsum > 0)) return 1.0;
  if (model) *model = e.E;
  return e.stats.score / (wsum * threshold * threshold);
}

double PairFocal(const std::vector<Camera>& cams, int a, int b) {
  return 0.5 * (cams[a].MeanFocal() + cams[b].MeanFocal());
}

}  // namespace

SyncResult EstimateTimeOffsets(const std::vector<Camera>& intrinsics, const std::vector<NormalizedSequence>& seqs,
                               const SyncOptions& o) {
  o.Check();
  const auto t0 = std::chrono::steady_clock::now();
  const int C = static_cast<int>(intrinsics.size());
  TRIPOSE_CHECK(C >= 2, "time offsets: need at least 2 cameras, got " << C);
  // The range: max_offset_s, and at most half the longest sequence (a short
  // sequence beside it, such as a static trial, only drops out of the larger
  // shifts).
  int64_t longest = 0;
  for (const NormalizedSequence& s : seqs) longest = std::max(longest, s.frames);
  SyncResult r;
  r.max_shift = static_cast<int>(std::min<int64_t>(std::llround(o.max_offset_s * o.fps), longest / 2));
  const int M = r.max_shift;
  for (int a = 0; a < C; ++a)
    for (int b = a + 1; b < C; ++b) {
      SyncPair p;
      p.cam_a = a;
      p.cam_b = b;
      r.pairs.push_back(p);
    }
  // Coarse: every shift on a third of the frames and half the samples
  // (every pair and shift on its own, over the threads: each cost depends on
  // nothing else); then per pair the three lowest local minima +-2 frames in
  // full.
  const int64_t P = static_cast<int64_t>(r.pairs.size()), S = 2 * M + 1;
  std::vector<double> coarse_all(static_cast<size_t>(P * S));
  ParallelFor(P * S, o.threads, [&](int64_t q) {
    const SyncPair& p = r.pairs[q / S];
    const double th = o.sampson_threshold_px / PairFocal(intrinsics, p.cam_a, p.cam_b);
    coarse_all[q] = ShiftCost(seqs, p.cam_a, p.cam_b, static_cast<int>(q % S) - M, std::max(10, o.max_frames / 3),
                              std::max(10, o.ransac_iterations / 2), th, o.min_confidence,
                              std::max(16, o.min_correspondences / 3), nullptr);
  });
  ParallelFor(P, o.threads, [&](int64_t k) {
    SyncPair& p = r.pairs[k];
    const double th = o.sampson_threshold_px / PairFocal(intrinsics, p.cam_a, p.cam_b);
    const std::vector<double> coarse(coarse_all.begin() + k * S, coarse_all.begin() + (k + 1) * S);
    std::vector<int> minima;
    for (int i = 0; i <= 2 * M; ++i) {
      if (!std::isfinite(coarse[i])) continue;
      const bool left = i == 0 || !std::isfinite(coarse[i - 1]) || coarse[i] <= coarse[i - 1];
      const bool right = i == 2 * M || !std::isfinite(coarse[i + 1]) || coarse[i] <= coarse[i + 1];
      if (left && right) minima.push_back(i);
    }
    if (minima.empty()) {
      p.failure = "too few shared keypoints at every shift";
      return;
    }
    std::sort(minima.begin(), minima.end(), [&](int x, int y) { return coarse[x] < coarse[y]; });
    if (minima.size() > 3) minima.resize(3);
    std::vector<double> fine(2 * M + 1, std::numeric_limits<double>::quiet_NaN());
    std::vector<int64_t> count(2 * M + 1, 0);
    std::vector<Eigen::Matrix3d> model(2 * M + 1, Eigen::Matrix3d::Zero());
    for (int m : minima)
      for (int i = std::max(0, m - 2); i <= std::min(2 * M, m + 2); ++i)
        if (!std::isfinite(fine[i]))
          fine[i] = ShiftCost(seqs, p.cam_a, p.cam_b, i - M, o.max_frames, o.ransac_iterations, th, o.min_confidence,
                              o.min_correspondences, &count[i], &model[i]);
    int best = -1;
    for (int i = 0; i <= 2 * M; ++i)
      if (std::isfinite(fine[i]) && (best < 0 || fine[i] < fine[best])) best = i;
    if (best < 0) {
      p.failure = "too few shared keypoints near the candidate shifts";
      return;
    }
    // The contrast: against the lowest cost at least 3 frames away, fine
    // where it was computed, coarse elsewhere.
    // The best shift's own model is tried on the other shifts too: where
    // it fits them as well (a person who does not move), the minimum was
    // RANSAC's luck, not the time.
    double away = std::numeric_limits<double>::infinity();
    for (int i = 0; i <= 2 * M; ++i) {
      if (std::abs(i - best) < 3) continue;
      double c = std::isfinite(fine[i]) ? fine[i] : coarse[i];
      if (!std::isfinite(c)) continue;
      const double m = ModelCost(seqs, p.cam_a, p.cam_b, i - M, std::max(10, o.max_frames / 3), model[best], th,
                                 o.min_confidence, std::max(16, o.min_correspondences / 3));
      if (std::isfinite(m)) c = std::min(c, m);
      away = std::min(away, c);
    }
    p.shift = best - M;
    p.cost = fine[best];
    p.correspondences = count[best];
    p.contrast = std::isfinite(away) && away > 0 ? p.cost / away : (M == 0 ? 0.0 : 1.0);
    // Distinct in ratio and in absolute terms: near-zero costs (a static
    // pose fits every shift) have ratios that mean nothing.
    const double gap = std::isfinite(away) ? away - p.cost : (M == 0 ? 1.0 : 0.0);
    p.valid = p.contrast <= o.min_contrast && gap >= o.min_gap;
    if (!p.valid) {
      std::ostringstream os;
      os << "no distinct shift: the best cost " << p.cost << " is " << p.contrast
         << " x (and " << gap << " below) the best 3 or more frames away (a slow or static motion?)";
      p.failure = os.str();
    }
  });

  // Offsets: weighted least squares o_b - o_a = shift over the valid pairs
  // reachable from camera 0, outlying pairs dropped.
  r.offset_frames.assign(C, 0.0);
  r.determined.assign(C, 0);
  r.determined[0] = 1;
  std::vector<char> use(r.pairs.size(), 0);
  for (size_t k = 0; k < r.pairs.size(); ++k) use[k] = r.pairs[k].valid;
  for (int round = 0; round < 3; ++round) {
    // Reachability from camera 0.
    std::vector<char> reach(C, 0);
    reach[0] = 1;
    for (bool grew = true; grew;) {
      grew = false;
      for (size_t k = 0; k < r.pairs.size(); ++k)
        if (use[k] && reach[r.pairs[k].cam_a] != reach[r.pairs[k].cam_b]) {
          reach[r.pairs[k].cam_a] = reach[r.pairs[k].cam_b] = 1;
          grew = true;
        }
    }
    std::vector<int> index(C, -1);
    int n = 0;
    for (int c = 1; c < C; ++c)
      if (reach[c]) index[c] = n++;
    Eigen::VectorXd x = Eigen::VectorXd::Zero(n);
    if (n > 0) {
      Eigen::MatrixXd A = Eigen::MatrixXd::Zero(n, n);
      Eigen::VectorXd rhs = Eigen::VectorXd::Zero(n);
      for (size_t k = 0; k < r.pairs.size(); ++k) {
        if (!use[k]) continue;
        const SyncPair& p = r.pairs[k];
        if (!reach[p.cam_a] || !reach[p.cam_b]) continue;
        const double wt = std::max(1e-3, 1.0 - p.contrast);
        const int ia = index[p.cam_a], ib = index[p.cam_b];
        // wt * (o_b - o_a - shift)^2
        if (ib >= 0) A(ib, ib) += wt, rhs(ib) += wt * p.shift;
        if (ia >= 0) A(ia, ia) += wt, rhs(ia) -= wt * p.shift;
        if (ia >= 0 && ib >= 0) A(ia, ib) -= wt, A(ib, ia) -= wt;
      }
      x = A.ldlt().solve(rhs);
    }
    for (int c = 0; c < C; ++c) {
      r.determined[c] = reach[c];
      r.offset_frames[c] = c > 0 && index[c] >= 0 ? x(index[c]) : 0.0;
    }
    bool dropped = false;
    for (size_t k = 0; k < r.pairs.size(); ++k) {
      if (!use[k]) continue;
      const SyncPair& p = r.pairs[k];
      if (std::abs(r.offset_frames[p.cam_b] - r.offset_frames[p.cam_a] - p.shift) > 1.0) {
        use[k] = 0;
        dropped = true;
        r.pairs[k].valid = false;
        r.pairs[k].failure = "disagrees with the other pairs by more than 1 frame";
      }
    }
    if (!dropped) break;
  }
  for (double& v : r.offset_frames) v = std::round(v) + 0.0;  // + 0.0: no "-0"
  {
    std::vector<std::string> unmeasured;
    for (int c = 1; c < C; ++c)
      if (!r.determined[c]) unmeasured.push_back("'" + intrinsics[c].name + "'");
    if (!unmeasured.empty()) {
      std::ostringstream os;
      os << (unmeasured.size() == 1 ? "camera " : "cameras ");
      for (size_t i = 0; i < unmeasured.size(); ++i) os << (i ? ", " : "") << unmeasured[i];
      os << ": the time offset against camera '" << intrinsics[0].name
         << "' could not be measured (no camera pair has a distinct best shift: the motion is too slow, or too "
            "little of it is seen by two cameras); assumed in sync. Give --sync none if the cameras are "
            "synchronised, or a --sync FILE of offsets";
      r.warnings.push_back(os.str());
    }
  }
  for (int c = 1; c < C; ++c)
    if (r.determined[c] && std::abs(r.offset_frames[c]) >= M && M > 0) {
      std::ostringstream os;
      os << "camera '" << intrinsics[c].name << "': its time offset (" << r.offset_frames[c]
         << " frames) is at the edge of the search (+-" << M << "): it may be larger; widen --sync-max-s";
      r.warnings.push_back(os.str());
    }
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return r;
}

namespace {

// Fractional frame t of a sequence of `frames`: the frame below it and the
// weight of the one after (a < 1e-9: t is that frame). False outside.
bool FrameAt(double t, int64_t frames, int64_t* f0, double* a) {
  const double fl = std::floor(t + 1e-9);
  *f0 = static_cast<int64_t>(fl);
  *a = t - fl;
  if (*a < 1e-9) *a = 0;
  return *f0 >= 0 && *f0 < frames && (*a == 0 || *f0 + 1 < frames);
}

// Camera c's observation of joint j at fractional frame t of sequence s.
bool Interpolate(const NormalizedSequence& s, double t, int j, int c, NormalizedObs* out) {
  int64_t f0 = 0;
  double a = 0;
  if (!FrameAt(t, s.frames, &f0, &a)) return false;
  const NormalizedObs& o0 = s.at(f0, j, c);
  if (!(o0.w > 0)) return false;
  if (a == 0) {
    *out = o0;
    return true;
  }
  const NormalizedObs& o1 = s.at(f0 + 1, j, c);
  if (!(o1.w > 0)) return false;
  out->x = (1 - a) * o0.x + a * o1.x;
  out->y = (1 - a) * o0.y + a * o1.y;
  out->w = std::min(o0.w, o1.w);
  return true;
}

}  // namespace

void RefineSubframeOffsets(const std::vector<Camera>& rig, const std::vector<NormalizedSequence>& seqs,
                           const SyncOptions& o, SyncResult* r) {
  o.Check();
  const auto t0 = std::chrono::steady_clock::now();
  const int C = static_cast<int>(rig.size());
  TRIPOSE_CHECK(static_cast<int>(r->offset_frames.size()) == C, "RefineSubframeOffsets: offsets for "
                                                                     << r->offset_frames.size() << " cameras, rig has "
                                                                     << C);
  // E of every ordered pair: x_b^T E_ab x_a = 0.
  std::vector<Eigen::Matrix3d> E(static_cast<size_t>(C) * C);
  for (int a = 0; a < C; ++a)
    for (int b = 0; b < C; ++b) {
      const Eigen::Matrix3d R = rig[b].cam_from_world_R * rig[a].cam_from_world_R.transpose();
      const Eigen::Vector3d t = rig[b].cam_from_world_t - R * rig[a].cam_from_world_t;
      E[a * C + b] = EssentialFromPose(R, t);
    }
  std::vector<std::pair<size_t, int64_t>> frames;
  for (size_t s = 0; s < seqs.size(); ++s)
    for (int64_t f = 0; f < seqs[s].frames; ++f) frames.emplace_back(s, f);
  const int64_t n = static_cast<int64_t>(frames.size());
  const int64_t take = std::min<int64_t>(n, 4 * o.max_frames);
  // Camera c at the whole frame k nearest its offset: the signed Sampson
  // residual against every other camera e (at its own offset) and its
  // derivative in time from c's central difference; the Gauss-Newton step
  // d = -sum w r g / sum w g^2 over the inliers gives offset k + d. (Not a
  // search over interpolated keypoints: interpolating averages two noisy
  // detections, which lowers the cost at half frames by itself.)
  auto step = [&](int c, double* offset, double* se) {
    const int64_t k = std::llround(*offset);
    double num = 0, den = 0, meat = 0;
    for (int64_t i = 0; i < take; ++i) {
      const auto& [s, f] = frames[static_cast<size_t>(take == n ? i : (i * n) / take)];
      const int64_t g = f + k;
      if (g < 2 || g + 2 >= seqs[s].frames) continue;
      for (int d = 0; d < C; ++d) {
        if (d == c || !r->determined[d]) continue;
        const double th = o.sampson_threshold_px / (0.5 * (rig[c].MeanFocal() + rig[d].MeanFocal()));
        const Eigen::Matrix3d& Ecd = E[c * C + d];
        for (int j = 0; j < kNumJoints; ++j) {
          const NormalizedObs& o0 = seqs[s].at(g, j, c);
          const NormalizedObs& om2 = seqs[s].at(g - 2, j, c);
          const NormalizedObs& om = seqs[s].at(g - 1, j, c);
          const NormalizedObs& op = seqs[s].at(g + 1, j, c);
          const NormalizedObs& op2 = seqs[s].at(g + 2, j, c);
          NormalizedObs od;
          if (!(o0.w > 0) || !(om.w > 0) || !(op.w > 0) || !(om2.w > 0) || !(op2.w > 0) || o0.w < o.min_confidence)
            continue;
          if (!Interpolate(seqs[s], f + r->offset_frames[d], j, d, &od) || od.w < o.min_confidence) continue;
          const Eigen::Vector3d xc(o0.x, o0.y, 1.0), xd(od.x, od.y, 1.0);
          // Savitzky-Golay (5 points, quadratic) derivative: a tenth of the
          // noise variance of one detection, where a central difference has
          // half, and a noisy derivative shrinks the step towards 0.
          const Eigen::Vector3d vc((2 * (op2.x - om2.x) + (op.x - om.x)) / 10.0,
                                   (2 * (op2.y - om2.y) + (op.y - om.y)) / 10.0, 0.0);
          const Eigen::Vector3d Ex = Ecd * xc, Etx = Ecd.transpose() * xd;
          const double norm = std::sqrt(Ex.x() * Ex.x() + Ex.y() * Ex.y() + Etx.x() * Etx.x() + Etx.y() * Etx.y());
          if (!(norm > 0)) continue;
          const double res = xd.dot(Ex) / norm;
          if (!(std::abs(res) < th)) continue;
          const double grad = xd.dot(Ecd * vc) / norm;
          const double w = std::min(o0.w, od.w);
          num += w * res * grad;
          den += w * grad * grad;
          meat += (w * res * grad) * (w * res * grad);
        }
      }
    }
    if (!(den > 0)) return false;
    const double d = std::clamp(-num / den, -1.0, 1.0);
    *offset = static_cast<double>(k) + d;
    *se = std::sqrt(meat) / den;  // sandwich standard error of the step
    return true;
  };
  for (int sweep = 0; sweep < 3; ++sweep)
    for (int c = 1; c < C; ++c) {
      if (!r->determined[c]) continue;
      double off = r->offset_frames[c], se = 0;
      for (int it = 0; it < 3; ++it) {
        const double before = off;
        if (!step(c, &off, &se) || std::abs(off - before) < 1e-3) break;
      }
      // A fraction the keypoints cannot tell from the whole frame (within
      // 3 standard errors, or below 0.05 frame) is not applied: shifting
      // interpolates, and a synchronised capture should stay as it is.
      const double whole = std::round(off);
      if (std::abs(off - whole) < std::max(0.05, 3 * se)) off = whole;
      r->offset_frames[c] = off + 0.0;
    }
  r->subframe = true;
  r->seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

std::vector<NormalizedSequence> ShiftSequences(const std::vector<NormalizedSequence>& seqs,
                                               const std::vector<double>& off) {
  std::vector<NormalizedSequence> out(seqs.size());
  for (size_t s = 0; s < seqs.size(); ++s) {
    const NormalizedSequence& in = seqs[s];
    TRIPOSE_CHECK(static_cast<int>(off.size()) == in.num_cameras,
                  "ShiftSequences: " << off.size() << " offsets for " << in.num_cameras << " cameras");
    NormalizedSequence& t = out[s];
    t.name = in.name;
    t.frames = in.frames;
    t.num_cameras = in.num_cameras;
    t.obs.assign(in.obs.size(), NormalizedObs());
    for (int64_t f = 0; f < in.frames; ++f)
      for (int j = 0; j < kNumJoints; ++j)
        for (int c = 0; c < in.num_cameras; ++c) {
          NormalizedObs v;
          if (Interpolate(in, f + off[c], j, c, &v)) t.at(f, j, c) = v;
        }
  }
  return out;
}

std::vector<MultiViewSequence> ShiftSequences(const std::vector<MultiViewSequence>& seqs,
                                              const std::vector<double>& off) {
  std::vector<MultiViewSequence> out(seqs.size());
  const float nan = std::numeric_limits<float>::quiet_NaN();
  for (size_t s = 0; s < seqs.size(); ++s) {
    const MultiViewSequence& in = seqs[s];
    TRIPOSE_CHECK(off.size() == in.kp2d_px.size(),
                  "ShiftSequences: " << off.size() << " offsets for " << in.kp2d_px.size() << " cameras");
    out[s].name = in.name;
    for (size_t c = 0; c < in.kp2d_px.size(); ++c) {
      const JointArray& a = in.kp2d_px[c];
      if (std::abs(off[c]) < 1e-12) {
        out[s].kp2d_px.push_back(a);
        continue;
      }
      JointArray b(a.frames, a.joints, a.channels, 0.f);
      for (int64_t f = 0; f < a.frames; ++f)
        for (int j = 0; j < a.joints; ++j) {
          float* q = b.at(f, j);
          q[0] = q[1] = nan;
          q[2] = 0.f;
          int64_t f0 = 0;
          double w1 = 0;
          if (!FrameAt(f + off[c], a.frames, &f0, &w1)) continue;
          const float* p0 = a.at(f0, j);
          if (!(p0[2] > 0) || !std::isfinite(p0[0]) || !std::isfinite(p0[1])) continue;
          if (w1 == 0) {
            q[0] = p0[0], q[1] = p0[1], q[2] = p0[2];
            continue;
          }
          const float* p1 = a.at(f0 + 1, j);
          if (!(p1[2] > 0) || !std::isfinite(p1[0]) || !std::isfinite(p1[1])) continue;
          q[0] = static_cast<float>((1 - w1) * p0[0] + w1 * p1[0]);
          q[1] = static_cast<float>((1 - w1) * p0[1] + w1 * p1[1]);
          q[2] = std::min(p0[2], p1[2]);
        }
      out[s].kp2d_px.push_back(std::move(b));
    }
  }
  return out;
}

bool AnyTimeOffset(const std::vector<Camera>& rig) {
  for (const Camera& c : rig)
    if (c.time_offset_frames != 0.0) return true;
  return false;
}

std::vector<MultiViewSequence> OnRigTimeline(const std::vector<Camera>& rig, std::vector<MultiViewSequence> seqs) {
  if (!AnyTimeOffset(rig)) return seqs;
  std::vector<double> off;
  for (const Camera& c : rig) off.push_back(c.time_offset_frames);
  return ShiftSequences(seqs, off);
}

}  // namespace tripose
