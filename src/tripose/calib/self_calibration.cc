#include "tripose/calib/self_calibration.h"

#include <algorithm>
#include <iomanip>
#include <chrono>
#include <cmath>
#include <limits>
#include <map>
#include <numeric>
#include <sstream>
#include <tuple>

#include "tripose/calib/parallel.h"
#include "tripose/calib/rig_triangulation.h"
#include "tripose/calib/sync.h"
#include "tripose/core/error.h"
#include "tripose/core/statistics.h"
#include "tripose/geometry/rotation.h"
#include "tripose/geometry/triangulation.h"

namespace tripose {

const char* CalibrationMethodName(CalibrationMethod m) { return m == CalibrationMethod::kPaper ? "paper" : "default"; }

SyncMode ParseSyncMode(const std::string& name, const std::string& where) {
  if (name == "auto") return SyncMode::kAuto;
  if (name == "none") return SyncMode::kNone;
  TRIPOSE_FAIL(where << ": expected auto or none, got '" << name << "'");
}

const char* FocalModelName(FocalModel m) {
  return m == FocalModel::kShared ? "shared" : m == FocalModel::kPerCamera ? "per-camera" : "auto";
}

FocalModel ParseFocalModel(const std::string& name, const std::string& where) {
  if (name == "auto") return FocalModel::kAuto;
  if (name == "shared") return FocalModel::kShared;
  if (name == "per-camera") return FocalModel::kPerCamera;
  TRIPOSE_FAIL(where << ": focal model must be 'auto', 'shared' or 'per-camera', got '" << name << "'");
}

CalibrationMethod ParseCalibrationMethod(const std::string& name, const std::string& where) {
  if (name == "default") return CalibrationMethod::kDefault;
  if (name == "paper") return CalibrationMethod::kPaper;
  TRIPOSE_FAIL(where << ": method must be 'default' or 'paper', got '" << name << "'");
}

void SelfCalibrationOptions::Check() const {
  pooling.Check();
  pair.Check();
  rig_init.Check();
  ba.Check();
  scale.Check();
  paper.Check();
  TRIPOSE_CHECK(ba_max_frames >= 0, "SelfCalibrationOptions.ba_max_frames: expected >= 0, got " << ba_max_frames);
  TRIPOSE_CHECK(ba_rounds >= 1 && ba_rounds <= 10,
                "SelfCalibrationOptions.ba_rounds: expected 1..10, got " << ba_rounds);
  TRIPOSE_CHECK(std::isfinite(outlier_px) && outlier_px >= 0,
                "SelfCalibrationOptions.outlier_px: expected >= 0 (0: automatic), got " << outlier_px);
  TRIPOSE_CHECK(
      min_observations_per_camera >= 1,
      "SelfCalibrationOptions.min_observations_per_camera: expected >= 1, got " << min_observations_per_camera);
  TRIPOSE_CHECK(threads >= 1, "SelfCalibrationOptions.threads: expected >= 1, got " << threads);
  TRIPOSE_CHECK(focal_search_steps >= 0 && focal_search_steps <= 99,
                "SelfCalibrationOptions.focal_search_steps: expected 0..99, got " << focal_search_steps);
  TRIPOSE_CHECK(std::isfinite(focal_search_range) && focal_search_range >= 1 && focal_search_range <= 10,
                "SelfCalibrationOptions.focal_search_range: expected 1..10, got " << focal_search_range);
  TRIPOSE_CHECK(std::isfinite(focal_model_margin) && focal_model_margin >= 0 && focal_model_margin < 1,
                "SelfCalibrationOptions.focal_model_margin: expected [0, 1), got " << focal_model_margin);
  sync.Check();
  TRIPOSE_CHECK(focal_max_passes >= 1 && focal_max_passes <= 20,
                "SelfCalibrationOptions.focal_max_passes: expected 1..20, got " << focal_max_passes);
  TRIPOSE_CHECK(std::isfinite(focal_pass_tolerance) && focal_pass_tolerance >= 0,
                "SelfCalibrationOptions.focal_pass_tolerance: expected >= 0, got " << focal_pass_tolerance);
  TRIPOSE_CHECK(focal_search_frames >= 10,
                "SelfCalibrationOptions.focal_search_frames: expected >= 10, got " << focal_search_frames);
}

namespace {

using Clock = std::chrono::steady_clock;
double Since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

void Log(const SelfCalibrationOptions& o, const std::string& line) {
  if (o.log) o.log(line);
}

// The reports say 0 px where nothing was measured (no observation of a
// camera), as they always have.
double QuantileOrZero(const std::vector<double>& v, double q) {
  const double x = Quantile(v, q);
  return std::isfinite(x) ? x : 0.0;
}

Json Mat3Json(const Eigen::Matrix3d& m) {
  Json j = Json::array();
  for (int r = 0; r < 3; ++r) j.push_back({m(r, 0), m(r, 1), m(r, 2)});
  return j;
}

// Input sanity: enough cameras, every camera sees the person, frames with two views.
bool CheckUsable(const std::vector<Camera>& cams, const std::vector<NormalizedSequence>& seqs,
                 const SelfCalibrationOptions& o, std::string* failure) {
  const int C = static_cast<int>(cams.size());
  TRIPOSE_REQUIRE(C >= 2, failure, "calibration: needs at least 2 cameras, the capture has " << C);
  TRIPOSE_REQUIRE(!seqs.empty(), failure, "calibration: the capture has no sequences");
  // The counts run over chunks of frames on o.threads threads; they are
  // integers, so the sums do not depend on the split.
  std::vector<int64_t> usable(C, 0);
  int64_t frames_two_views = 0, frames = 0;
  const double min_conf = std::max(o.pooling.min_confidence, 1e-9);
  const int P = C * (C - 1) / 2;
  std::vector<int64_t> shared(P, 0), same(P, 0);
  constexpr int64_t kChunk = 4096;
  for (const NormalizedSequence& s : seqs) {
    TRIPOSE_CHECK(s.num_cameras == C,
                  "calibration: sequence '" << s.name << "' has " << s.num_cameras << " cameras, expected " << C);
    frames += s.frames;
    const int64_t chunks = (s.frames + kChunk - 1) / kChunk;
    // Per chunk: usable keypoints per camera, frames with two views, and per
    // pair the shared observations and those with the same coordinates.
    std::vector<std::vector<int64_t>> part(chunks, std::vector<int64_t>(C + 1 + 2 * P, 0));
    ParallelFor(chunks, o.threads, [&](int64_t ci) {
      std::vector<int64_t>& q = part[ci];
      for (int64_t f = ci * kChunk; f < std::min(s.frames, (ci + 1) * kChunk); ++f) {
        int views = 0;
        for (int c = 0; c < C; ++c) {
          int n = 0;
          for (int j = 0; j < kNumJoints; ++j) n += s.at(f, j, c).w >= min_conf;
          q[c] += n;
          views += n >= 8;
        }
        q[C] += views >= 2;
        int p = 0;
        for (int a = 0; a < C; ++a)
          for (int b = a + 1; b < C; ++b, ++p)
            for (int j = 0; j < kNumJoints; ++j) {
              const NormalizedObs& oa = s.at(f, j, a);
              const NormalizedObs& ob = s.at(f, j, b);
              if (oa.w < min_conf || ob.w < min_conf) continue;
              ++q[C + 1 + p];
              q[C + 1 + P + p] += std::abs(oa.x - ob.x) < 1e-9 && std::abs(oa.y - ob.y) < 1e-9;
            }
      }
    });
    for (const std::vector<int64_t>& q : part) {
      for (int c = 0; c < C; ++c) usable[c] += q[c];
      frames_two_views += q[C];
      for (int p = 0; p < P; ++p) {
        shared[p] += q[C + 1 + p];
        same[p] += q[C + 1 + P + p];
      }
    }
  }
  TRIPOSE_REQUIRE(frames > 0, failure, "calibration: the capture's sequences have no frames");
  for (int c = 0; c < C; ++c)
    TRIPOSE_REQUIRE(usable[c] >= o.min_observations_per_camera, failure,
                    "calibration: camera '"
                        << cams[c].name << "' "
                        << (usable[c] == 0 ? "never sees the person: " : "has too few keypoints to calibrate: ")
                        << usable[c] << " keypoints with confidence >= " << min_conf << " in " << frames
                        << " frames (need " << o.min_observations_per_camera << ")");
  // The same camera listed twice (or one camera's keypoints copied under
  // another name): every shared observation has the same normalised
  // coordinates, the pair has no baseline and any E fits it.
  {
    int p = 0;
    for (int a = 0; a < C; ++a)
      for (int b = a + 1; b < C; ++b, ++p)
        TRIPOSE_REQUIRE(shared[p] < 8 || same[p] < 0.9 * shared[p], failure,
                        "calibration: cameras '" << cams[a].name << "' and '" << cams[b].name
                                                 << "' have the same keypoints in " << same[p] << " of "
                                                 << shared[p]
                                                 << " shared observations (the same camera listed twice?): remove one");
  }
  TRIPOSE_REQUIRE(frames_two_views > 0, failure,
                  "calibration: fewer than 2 usable views in every frame (a usable view has >= 8 "
                  "keypoints with confidence >= "
                      << min_conf << ")");
  return true;
}

// Frames for BA and the rig initialisation: frames with >= 2 usable views,
// evenly spread over the capture, at most max_frames in all.
std::vector<std::vector<int64_t>> SelectFrames(const std::vector<NormalizedSequence>& seqs, double min_conf,
                                               int max_frames, int threads) {
  std::vector<std::pair<int, int64_t>> eligible;
  constexpr int64_t kChunk = 4096;
  for (size_t s = 0; s < seqs.size(); ++s) {
    const int C = seqs[s].num_cameras;
    const int64_t F = seqs[s].frames;
    // Per frame, on the threads in chunks: does it have two usable views?
    std::vector<char> ok(static_cast<size_t>(F), 0);
    ParallelFor((F + kChunk - 1) / kChunk, threads, [&](int64_t ci) {
      for (int64_t f = ci * kChunk; f < std::min(F, (ci + 1) * kChunk); ++f) {
        int views = 0;
        for (int c = 0; c < C; ++c) {
          int n = 0;
          for (int j = 0; j < kNumJoints; ++j) n += seqs[s].at(f, j, c).w >= min_conf;
          views += n >= 8;
        }
        ok[static_cast<size_t>(f)] = views >= 2;
      }
    });
    for (int64_t f = 0; f < F; ++f)
      if (ok[static_cast<size_t>(f)]) eligible.emplace_back(static_cast<int>(s), f);
  }
  std::vector<std::vector<int64_t>> out(seqs.size());
  const int64_t n = static_cast<int64_t>(eligible.size());
  const int64_t take = max_frames > 0 ? std::min<int64_t>(n, max_frames) : n;
  for (int64_t i = 0; i < take; ++i) {
    const auto& e = eligible[static_cast<size_t>(take == n ? i : (i * n) / take)];
    out[e.first].push_back(e.second);
  }
  return out;
}

struct Track {
  int seq;
  int64_t frame;
  int joint;
};

// Builds the BA problem for the selected frames with the current rig: each
// track is triangulated (view RANSAC at `outlier_px`), only the views used
// become observations.
void BuildProblem(const std::vector<Camera>& rig, const std::vector<Camera>& intrinsics,
                  const std::vector<NormalizedSequence>& seqs, const std::vector<std::vector<int64_t>>& frames,
                  double min_conf, double outlier_px, int threads, BAProblem* problem, std::vector<Track>* tracks,
                  int64_t* dropped) {
  const int C = static_cast<int>(rig.size());
  std::vector<Track> all;
  for (size_t s = 0; s < seqs.size(); ++s)
    for (int64_t f : frames[s])
      for (int j = 0; j < kNumJoints; ++j) all.push_back({static_cast<int>(s), f, j});
  std::vector<Eigen::Matrix<double, 3, 4>> P(C);
  for (int c = 0; c < C; ++c) {
    P[c].leftCols<3>() = rig[c].cam_from_world_R;
    P[c].col(3) = rig[c].cam_from_world_t;
  }
  std::vector<double> focal_ratio(C);
  for (int c = 0; c < C; ++c) focal_ratio[c] = intrinsics[c].MeanFocal() / rig[c].MeanFocal();
  TriangulationOptions to;
  to.view_outlier_px = outlier_px;
  std::vector<TriangulatedPoint> tp(all.size());
  std::vector<unsigned> offered(all.size(), 0);
  const int64_t chunk = 256;
  const int64_t chunks = (static_cast<int64_t>(all.size()) + chunk - 1) / chunk;
  ParallelFor(chunks, threads, [&](int64_t ci) {
    std::vector<ViewObservation> views;
    std::vector<int> cams;
    for (int64_t i = ci * chunk; i < std::min<int64_t>((ci + 1) * chunk, all.size()); ++i) {
      const Track& t = all[i];
      views.clear();
      cams.clear();
      for (int c = 0; c < C; ++c) {
        const NormalizedObs& o = seqs[t.seq].at(t.frame, t.joint, c);
        if (o.w <= 0 || o.w < min_conf) continue;
        ViewObservation v;
        v.P = P[c];
        // The sequences are normalised with `intrinsics`; a refined focal
        // scales the normalised coordinates (exact without distortion).
        v.x = Eigen::Vector2d(o.x, o.y) * focal_ratio[c];
        v.weight = o.w;
        v.focal_px = rig[c].MeanFocal();
        views.push_back(v);
        cams.push_back(c);
      }
      if (views.size() < 2) continue;
      TriangulatedPoint p = TriangulateMultiView(views, to);
      if (!p.valid) continue;
      unsigned cam_mask = 0, off = 0;
      for (size_t k = 0; k < cams.size(); ++k) {
        off |= 1u << cams[k];
        if (p.views_used_mask >> k & 1u) cam_mask |= 1u << cams[k];
      }
      p.views_used_mask = cam_mask;
      tp[i] = p;
      offered[i] = off;
    }
  });
  problem->cameras = rig;
  problem->points.clear();
  problem->observations.clear();
  tracks->clear();
  *dropped = 0;
  for (size_t i = 0; i < all.size(); ++i) {
    if (!tp[i].valid) {
      *dropped += __builtin_popcount(offered[i]);
      continue;
    }
    const int64_t pid = static_cast<int64_t>(problem->points.size());
    problem->points.push_back(tp[i].point_in_world);
    tracks->push_back(all[i]);
    for (int c = 0; c < C; ++c) {
      if (!(offered[i] >> c & 1u)) continue;
      if (!(tp[i].views_used_mask >> c & 1u)) {
        ++*dropped;
        continue;
      }
      const NormalizedObs& o = seqs[all[i].seq].at(all[i].frame, all[i].joint, c);
      BAObservation ob;
      ob.camera = c;
      ob.point = pid;
      ob.kp2d_px = intrinsics[c].NormalizedToPixel(Eigen::Vector2d(o.x, o.y));
      ob.weight = o.w;
      problem->observations.push_back(ob);
    }
  }
}

// The covariance of a least-squares fit assumes independent residuals. A
// detector's errors persist over frames (a joint placed a few pixels off
// for a whole pose), so consecutive BA frames say less than their count:
// the variance is larger by tau = 1 + 2 sum_k rho_k, rho_k the lag-k
// autocorrelation of the residuals along each (sequence, joint, camera)
// track over the BA frames in time order (pooled over tracks; summed while
// rho_k >= 0.05, k <= 30). Returns tau >= 1.
double ResidualCorrelationInflation(const BAProblem& problem, const std::vector<Track>& tracks) {
  std::map<std::tuple<int, int, int>, std::vector<std::pair<int64_t, Eigen::Vector2d>>> series;
  for (const BAObservation& ob : problem.observations) {
    const Track& t = tracks[static_cast<size_t>(ob.point)];
    const Camera& c = problem.cameras[ob.camera];
    const Eigen::Vector3d& X = problem.points[ob.point];
    if (!(c.WorldToCam(X).z() > 0)) continue;
    series[{t.seq, t.joint, ob.camera}].emplace_back(t.frame, c.Project(X) - ob.kp2d_px);
  }
  double r0 = 0;
  for (auto& [key, v] : series) {
    std::sort(v.begin(), v.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
    for (const auto& e : v) r0 += e.second.squaredNorm();
  }
  if (!(r0 > 0)) return 1.0;
  double tau = 1.0;
  for (int k = 1; k <= 30; ++k) {
    double rk = 0;
    int64_t pairs = 0;
    for (const auto& [key, v] : series)
      for (size_t i = 0; i + k < v.size(); ++i) {
        rk += v[i].second.dot(v[i + k].second);
        ++pairs;
      }
    if (pairs == 0) break;
    const double rho = rk / r0;
    if (rho < 0.05) break;
    tau += 2.0 * rho;
  }
  return tau;
}

bool AnyFocalGuess(const std::vector<Camera>& cams) {
  for (const Camera& c : cams)
    if (c.focal_is_guess) return true;
  return false;
}

void ApplyScale(double s, std::vector<Camera>* cams) {
  for (Camera& c : *cams) c.cam_from_world_t *= s;
}

bool CalibrateDefault(const std::vector<Camera>& intrinsics, const std::vector<NormalizedSequence>& seqs,
                      const SelfCalibrationOptions& o, SelfCalibrationResult* result, std::string* failure,
                      const std::vector<int>& focal_group = {}) {
  SelfCalibrationResult& r = *result;
  r.method = CalibrationMethod::kDefault;
  const int C = static_cast<int>(intrinsics.size());
  auto t0 = Clock::now();

  // 1. Pairs: each task pools one pair's correspondences, estimates its
  // pose and frees them, so the threads share the pooling, the freeing
  // and the memory (two pairs' correspondences at a time on 2 threads,
  // not all of them).
  std::vector<std::pair<int, int>> ab;
  for (int a = 0; a < C; ++a)
    for (int b = a + 1; b < C; ++b) ab.emplace_back(a, b);
  r.pairs.resize(ab.size());
  PairPoseOptions po = o.pair;
  po.threads = 1;
  ParallelFor(static_cast<int64_t>(ab.size()), o.threads, [&](int64_t k) {
    const auto [a, b] = ab[static_cast<size_t>(k)];
    const PairCorrespondences pc = PoolPairCorrespondences(seqs, o.pooling, nullptr, a, b);
    const double focal = 0.5 * (intrinsics[a].MeanFocal() + intrinsics[b].MeanFocal());
    r.pairs[k] = EstimatePairPose(pc, focal, po);
    r.pairs[k].inlier_mask.clear();
    r.pairs[k].inlier_mask.shrink_to_fit();
  });
  for (const PairPoseResult& p : r.pairs) {
    std::ostringstream os;
    os << "  " << intrinsics[p.cam_a].name << " - " << intrinsics[p.cam_b].name << ": " << p.BriefReport();
    Log(o, os.str());
  }
  r.timing.emplace_back("pairs", Since(t0));
  t0 = Clock::now();

  // 2. One rig.
  const std::vector<std::vector<int64_t>> frames =
      SelectFrames(seqs, std::max(1e-9, o.pooling.min_confidence), o.ba_max_frames > 0 ? o.ba_max_frames : 1500,
                   o.threads);
  for (const auto& f : frames) r.ba_frames += static_cast<int64_t>(f.size());
  RigInitResult init;
  std::string init_failure;
  RigInitOptions rig_init = o.rig_init;
  rig_init.threads = o.threads;
  if (!TryInitializeRig(intrinsics, r.pairs, seqs, frames, rig_init, &init, &init_failure)) {
    // Say why the pairs were rejected, so the message explains itself.
    std::ostringstream os;
    os << init_failure;
    std::string sep = "; rejected pairs: ";
    for (const PairPoseResult& p : r.pairs)
      if (!p.valid) {
        os << sep << intrinsics[p.cam_a].name << "-" << intrinsics[p.cam_b].name << ": " << p.failure;
        sep = "; ";
      }
    *failure = os.str();
    return false;
  }
  r.tree_parent = init.tree_parent;
  std::vector<Camera> rig = init.cameras;
  r.timing.emplace_back("rig_init", Since(t0));
  t0 = Clock::now();

  // 3. Bundle adjustment rounds.
  BAProblem problem;
  std::vector<Track> tracks;
  double outlier_px = 30.0;
  if (o.ba_max_frames > 0) {
    for (int round = 0; round < o.ba_rounds; ++round) {
      int64_t dropped = 0;
      BuildProblem(rig, intrinsics, seqs, frames, std::max(1e-9, o.pooling.min_confidence), outlier_px, o.threads,
                   &problem, &tracks, &dropped);
      problem.gauge_camera = init.gauge_camera;
      problem.focal_group = focal_group;
      TRIPOSE_REQUIRE(!problem.observations.empty(), failure,
                      "calibration: no keypoint could be triangulated with the initial rig");
      BundleAdjustmentOptions bo = o.ba;
      bo.threads = o.threads;
      bo.compute_covariance = o.uncertainty && round + 1 == o.ba_rounds;
      r.ba = BundleAdjust(bo, &problem);
      r.ba_observations_dropped = dropped;
      {
        std::ostringstream os;
        os << "  BA round " << round + 1 << " (view outlier threshold " << outlier_px << " px, " << dropped
           << " observations left out): " << r.ba.BriefReport();
        Log(o, os.str());
      }
      if (!r.ba.success) break;
      rig = problem.cameras;
      // Next round's threshold from this round's residuals.
      std::vector<double> comps;
      for (size_t i = 0; i < problem.observations.size(); ++i) {
        const BAObservation& ob = problem.observations[i];
        const Eigen::Vector2d d = rig[ob.camera].Project(problem.points[ob.point]) - ob.kp2d_px;
        comps.push_back(std::abs(d.x()));
        comps.push_back(std::abs(d.y()));
      }
      const double sigma = comps.empty() ? 0.0 : RobustSigmaOfAbs(comps);
      outlier_px = o.outlier_px > 0 ? o.outlier_px : std::max(12.0, 6.0 * sigma);
    }
  } else {
    int64_t dropped = 0;
    BuildProblem(rig, intrinsics, seqs, frames, std::max(1e-9, o.pooling.min_confidence), outlier_px, o.threads,
                 &problem, &tracks, &dropped);
    r.ba_observations_dropped = dropped;
  }
  if (o.uncertainty && r.ba.success && !r.ba.rotation_sigma_deg.empty()) {
    r.uncertainty_inflation = ResidualCorrelationInflation(problem, tracks);
    const double k = std::sqrt(r.uncertainty_inflation);
    for (double& v : r.ba.rotation_sigma_deg) v *= k;
    for (double& v : r.ba.focal_sigma_rel) v *= k;
  }
  // Given focal lengths, checked: the same problem with the focal free. A
  // focal the keypoints pull away from (CalibrationWarnings) is a wrong
  // calibration file or a zoomed lens.
  if (o.uncertainty && o.check_given_focal && !o.ba.refine_focal && r.ba.success && o.ba_max_frames > 0) {
    BAProblem probe = problem;
    BundleAdjustmentOptions bo = o.ba;
    bo.threads = o.threads;
    bo.refine_focal = true;
    bo.compute_covariance = true;
    bo.max_iterations = std::min(bo.max_iterations, 30);
    // The pull is compared with a few percent (kFocalPullMin) and its sigma;
    // 1e-5 per iteration is far below either, and the focal-depth trade-off
    // otherwise keeps the free focal creeping for many more iterations.
    bo.camera_tolerance = std::max(bo.camera_tolerance, 1e-5);
    bo.loss_px = r.ba.loss_px;
    const BundleAdjustmentSummary ps = BundleAdjust(bo, &probe);
    Log(o, "  given-focal check (the last BA again, focal free): " + ps.BriefReport());
    if (ps.success) {
      r.focal_pull.assign(C, std::numeric_limits<double>::quiet_NaN());
      r.focal_pull_sigma.assign(C, std::numeric_limits<double>::quiet_NaN());
      const double k = std::sqrt(r.uncertainty_inflation);
      for (int c = 0; c < C; ++c) {
        r.focal_pull[c] = probe.cameras[c].MeanFocal() / problem.cameras[c].MeanFocal() - 1.0;
        if (c < static_cast<int>(ps.focal_sigma_rel.size())) r.focal_pull_sigma[c] = k * ps.focal_sigma_rel[c];
      }
    }
  }
  r.timing.emplace_back("bundle_adjustment", Since(t0));
  t0 = Clock::now();

  // 4. Metric scale from the bones of the BA points.
  {
    std::map<std::pair<int, int64_t>, int64_t> row;
    for (const Track& t : tracks) row.emplace(std::make_pair(t.seq, t.frame), static_cast<int64_t>(row.size()));
    JointArray poses(static_cast<int64_t>(row.size()), kNumJoints, 3, std::numeric_limits<float>::quiet_NaN());
    for (size_t i = 0; i < tracks.size(); ++i) {
      const int64_t f = row[std::make_pair(tracks[i].seq, tracks[i].frame)];
      float* p = poses.at(f, tracks[i].joint);
      for (int k = 0; k < 3; ++k) p[k] = static_cast<float>(problem.points[i][k]);
    }
    r.scale = EstimateScaleFromBones({&poses}, o.scale);
    TRIPOSE_REQUIRE(r.scale.ok, failure,
                    "calibration: no frame has enough triangulated bones to fix the scale (need "
                        << o.scale.min_bones_per_frame << " per frame)");
    ApplyScale(r.scale.scale, &rig);
    for (Eigen::Vector3d& p : problem.points) p *= r.scale.scale;
    problem.cameras = rig;
    std::ostringstream os;
    os << (o.scale.bone_lengths_m.empty() ? std::string("bone-length prior (H36M mean bone lengths)")
           : o.scale.prior_source.empty() ? std::string("bone-length prior (user)")
                                          : "bone-length prior (" + o.scale.prior_source + ")")
       << ": median of " << r.scale.bones_used << " bone ratios over " << r.scale.frames_used << " frames";
    r.scale_source = os.str();
  }
  r.timing.emplace_back("scale", Since(t0));

  // Reprojection statistics of the final rig over the observations used.
  const std::vector<double> err = ReprojectionErrorsPx(problem);
  r.reproj_median_px = QuantileOrZero(err, 0.5);
  r.reproj_p90_px = QuantileOrZero(err, 0.9);
  r.camera_reproj_median_px.assign(C, 0.0);
  for (int c = 0; c < C; ++c) {
    std::vector<double> e;
    for (size_t i = 0; i < err.size(); ++i)
      if (problem.observations[i].camera == c) e.push_back(err[i]);
    r.camera_reproj_median_px[c] = QuantileOrZero(e, 0.5);
  }
  r.cameras = rig;
  return true;
}

bool CalibratePaper(const std::vector<Camera>& intrinsics, const std::vector<NormalizedSequence>& seqs,
                    const SelfCalibrationOptions& o, SelfCalibrationResult* result, std::string* failure) {
  SelfCalibrationResult& r = *result;
  r.method = CalibrationMethod::kPaper;
  const int C = static_cast<int>(intrinsics.size());
  auto t0 = Clock::now();
  const auto frames = SolvePaperFrames(intrinsics, seqs, o.paper, o.threads, [&](int64_t done, int64_t total) {
    std::ostringstream os;
    os << "  per-frame solutions: " << done << " / " << total << " frames (" << 100 * done / total << "%), "
       << Since(t0) << " s";
    Log(o, os.str());
  });
  r.timing.emplace_back("per_frame", Since(t0));
  for (size_t s = 0; s < seqs.size(); ++s) r.paper_frames.Add(PaperSequenceKey(intrinsics, seqs[s], o.paper), frames[s]);
  t0 = Clock::now();
  r.paper_pairs = AggregatePaperPairs(C, frames);
  std::vector<PairPoseResult> as_pairs;
  std::vector<int> pa, pb;
  std::vector<Eigen::Vector3d> tab;
  std::vector<double> w;
  int64_t total_valid = 0;
  for (const PaperPairAggregate& a : r.paper_pairs) {
    PairPoseResult p;
    p.cam_a = a.cam_a;
    p.cam_b = a.cam_b;
    p.valid = a.frames_valid > 0;
    p.pose.R = a.b_from_a_R;
    p.pose.t = a.b_from_a_t.normalized();
    p.num_inliers = a.frames_valid;
    p.num_correspondences = a.frames_valid;
    if (!p.valid) p.failure = "no frame where both views pass the view filter and give a relative pose";
    as_pairs.push_back(p);
    total_valid += a.frames_valid;
    if (p.valid) {
      pa.push_back(a.cam_a);
      pb.push_back(a.cam_b);
      tab.push_back(a.b_from_a_t);
      w.push_back(static_cast<double>(a.frames_valid));
    }
    std::ostringstream os;
    os << "  " << intrinsics[a.cam_a].name << " - " << intrinsics[a.cam_b].name << ": " << a.frames_valid
       << " frames, rotation spread " << a.rotation_spread_deg << " deg";
    Log(o, os.str());
  }
  TRIPOSE_REQUIRE(total_valid > 0, failure,
                  "calibration (paper method): no frame has two views that pass the view filter (mean "
                  "confidence >= "
                      << o.paper.view_filter.min_mean_confidence
                      << ", every joint >= " << o.paper.view_filter.min_joint_confidence
                      << ") and give a relative pose; try --method default or --no-view-filter");
  std::vector<Eigen::Matrix3d> R;
  std::string error;
  TRIPOSE_REQUIRE(AverageRotations(C, as_pairs, o.rig_init.rotation_averaging_iterations, &R, &r.tree_parent, &error),
                  failure, "calibration (paper method): " << error);
  const std::vector<Eigen::Vector3d> t = PositionsFromRelativeTranslations(R, pa, pb, tab, w);
  r.cameras = intrinsics;
  for (int c = 0; c < C; ++c) {
    r.cameras[c].cam_from_world_R = R[c];
    r.cameras[c].cam_from_world_t = t[c];
  }
  r.pairs = as_pairs;
  r.scale.ok = true;
  r.scale.scale = 1.0;
  r.scale.frames_used = total_valid;
  r.scale_source = "bone-length prior per frame and pair (paper method), median translation over frames";
  // Reprojection of the multi-view triangulation with the averaged rig, on the frames the method used.
  std::vector<double> q;
  RigTriangulationOptions to;
  to.threads = o.threads;
  r.camera_reproj_median_px.assign(C, 0.0);
  for (size_t s = 0; s < seqs.size(); ++s) {
    const RigTriangulation tri = TriangulateWithRig(r.cameras, seqs[s], to);
    for (int64_t f = 0; f < seqs[s].frames; ++f) {
      if (frames[s][f].reference_camera < 0) continue;
      for (int j = 0; j < kNumJoints; ++j) q.push_back(tri.quality_px[static_cast<size_t>(f) * kNumJoints + j]);
    }
  }
  r.reproj_median_px = QuantileOrZero(q, 0.5);
  r.reproj_p90_px = QuantileOrZero(q, 0.9);
  r.timing.emplace_back("aggregate", Since(t0));
  return true;
}

}  // namespace

namespace {

// Mean inlier ratio of each camera's pairs (NaN without a pair).
std::vector<double> CameraInlierRatios(const SelfCalibrationResult& r) {
  const size_t C = r.cameras.size();
  std::vector<double> sum(C, 0.0), n(C, 0.0);
  for (const PairPoseResult& p : r.pairs) {
    if (p.num_correspondences <= 0) continue;
    const double ratio = static_cast<double>(p.num_inliers) / p.num_correspondences;
    for (int c : {p.cam_a, p.cam_b})
      if (c >= 0 && static_cast<size_t>(c) < C) sum[c] += ratio, n[c] += 1;
  }
  std::vector<double> out(C, std::numeric_limits<double>::quiet_NaN());
  for (size_t c = 0; c < C; ++c)
    if (n[c] > 0) out[c] = sum[c] / n[c];
  return out;
}

// The sequences as normalised by cameras whose focal length is multiplied
// by factor[c] (principal point unchanged; exact without distortion, which a
// guessed camera does not have); with `keep`, only those frames.
std::vector<NormalizedSequence> WithFocalFactors(const std::vector<NormalizedSequence>& seqs,
                                                 const std::vector<double>& factor,
                                                 const std::vector<std::vector<int64_t>>* keep) {
  std::vector<NormalizedSequence> out(seqs.size());
  for (size_t s = 0; s < seqs.size(); ++s) {
    const NormalizedSequence& in = seqs[s];
    NormalizedSequence& t = out[s];
    t.name = in.name;
    t.num_cameras = in.num_cameras;
    const size_t block = static_cast<size_t>(kNumJoints) * in.num_cameras;
    if (keep) {
      t.frames = static_cast<int64_t>((*keep)[s].size());
      t.obs.reserve(block * t.frames);
      for (int64_t f : (*keep)[s]) t.obs.insert(t.obs.end(), in.frame(f), in.frame(f) + block);
    } else {
      t.frames = in.frames;
      t.obs = in.obs;
    }
    for (size_t i = 0; i < t.obs.size(); ++i) {
      const double k = factor[i % in.num_cameras];
      t.obs[i].x /= k;
      t.obs[i].y /= k;
    }
  }
  return out;
}

std::vector<Camera> WithFocalFactors(std::vector<Camera> cams, const std::vector<double>& factor) {
  for (size_t c = 0; c < cams.size(); ++c) {
    cams[c].K(0, 0) *= factor[c];
    cams[c].K(1, 1) *= factor[c];
    cams[c].K(0, 1) *= factor[c];
  }
  return cams;
}

// How well a rig explains the keypoints of `frames`, in pixels, comparable
// between rigs: every (frame, joint) seen twice is triangulated (view
// RANSAC at kScoreCapPx); the RMS over the offered observations of the
// reprojection error capped at kScoreCapPx (an observation left out counts
// as the cap).
constexpr double kScoreCapPx = 30.0;
double RigScorePx(const std::vector<Camera>& rig, const std::vector<Camera>& intrinsics,
                  const std::vector<NormalizedSequence>& seqs, const std::vector<std::vector<int64_t>>& frames,
                  double min_conf, int threads) {
  BAProblem problem;
  std::vector<Track> tracks;
  int64_t dropped = 0;
  BuildProblem(rig, intrinsics, seqs, frames, min_conf, kScoreCapPx, threads, &problem, &tracks, &dropped);
  double sum = static_cast<double>(dropped) * kScoreCapPx * kScoreCapPx;
  const std::vector<double> err = ReprojectionErrorsPx(problem);
  for (double e : err) {
    const double c = std::isfinite(e) ? std::min(e, kScoreCapPx) : kScoreCapPx;
    sum += c * c;
  }
  const double n = static_cast<double>(err.size()) + static_cast<double>(dropped);
  return n > 0 ? std::sqrt(sum / n) : std::numeric_limits<double>::infinity();
}

// Guessed focal lengths (Camera::focal_is_guess): the guessed cameras'
// focal is multiplied by common factors from 1/range to range (log-spaced),
// and the default method (with focal refinement, fewer frames and rounds)
// is run from each; the factor whose rig has the lowest RigScorePx wins.
// Bundle adjustment alone only moves a focal by its bounds per round and
// starts from pair poses that a focal far off bends, so a guess 50% off
// would otherwise end in a wrong minimum.
double SearchFocalFactor(const std::vector<Camera>& intrinsics, const std::vector<NormalizedSequence>& seqs,
                         const SelfCalibrationOptions& o, std::vector<std::pair<double, double>>* scores) {
  const int C = static_cast<int>(intrinsics.size());
  const double min_conf = std::max(1e-9, o.pooling.min_confidence);
  const std::vector<std::vector<int64_t>> frames = SelectFrames(seqs, min_conf, o.focal_search_frames, o.threads);
  const std::vector<NormalizedSequence> sub = WithFocalFactors(seqs, std::vector<double>(C, 1.0), &frames);
  std::vector<std::vector<int64_t>> all(sub.size());
  for (size_t s = 0; s < sub.size(); ++s) {
    all[s].resize(static_cast<size_t>(sub[s].frames));
    std::iota(all[s].begin(), all[s].end(), int64_t{0});
  }
  SelfCalibrationOptions so = o;
  so.log = nullptr;
  so.ba_max_frames = o.focal_search_frames;
  so.ba_rounds = 2;
  so.uncertainty = false;
  // A wrong focal makes the pairs' inlier ratio low and RANSAC run long;
  // the search only needs a rough rig from each factor.
  so.pair.ransac_max_iterations = std::min(so.pair.ransac_max_iterations, 1000);
  so.pair.max_ransac_points = std::min(so.pair.max_ransac_points, 2000);
  const int steps = o.focal_search_steps;
  std::vector<double> factors(steps);
  for (int k = 0; k < steps; ++k)
    factors[k] = steps == 1 ? 1.0 : std::pow(o.focal_search_range, 2.0 * k / (steps - 1) - 1.0);
  std::vector<std::pair<double, double>> out(steps);
  for (int k = 0; k < steps; ++k) {
    std::vector<double> f(C, 1.0);
    for (int c = 0; c < C; ++c)
      if (intrinsics[c].focal_is_guess) f[c] = factors[k];
    const std::vector<Camera> intr = WithFocalFactors(intrinsics, f);
    const std::vector<NormalizedSequence> sk = WithFocalFactors(sub, f, nullptr);
    SelfCalibrationResult rr;
    std::string failure;
    double score = std::numeric_limits<double>::infinity();
    if (CalibrateDefault(intr, sk, so, &rr, &failure))
      score = RigScorePx(rr.cameras, intr, sk, all, min_conf, o.threads);
    out[k] = {factors[k], score};
    std::ostringstream os;
    os << "  focal search: guessed focal x " << std::fixed << std::setprecision(3) << factors[k] << ": ";
    if (std::isfinite(score))
      os << "score " << std::setprecision(2) << score << " px";
    else
      os << "no rig (" << failure << ")";
    Log(o, os.str());
  }
  size_t best = 0;
  for (size_t k = 1; k < out.size(); ++k)
    if (out[k].second < out[best].second) best = k;
  if (scores) *scores = out;
  return std::isfinite(out[best].second) ? out[best].first : 1.0;
}

// Cameras that share a focal scale under FocalModel::kShared: guessed
// cameras with the same image size and the same guess (the same camera
// model, as a rig usually is); every other camera on its own.
std::vector<int> SharedFocalGroups(const std::vector<Camera>& cams) {
  std::vector<int> g(cams.size());
  for (size_t c = 0; c < cams.size(); ++c) {
    g[c] = static_cast<int>(c);
    if (!cams[c].focal_is_guess) continue;
    for (size_t d = 0; d < c; ++d)
      if (cams[d].focal_is_guess && cams[d].width == cams[c].width && cams[d].height == cams[c].height &&
          std::abs(cams[d].MeanFocal() - cams[c].MeanFocal()) <= 1e-6 * cams[c].MeanFocal()) {
        g[c] = g[d];
        break;
      }
  }
  return g;
}

// Whole solves (pairs, rig, BA) from `total` (per camera: focal / guess),
// each from the focal lengths the last one refined, until none moves by
// more than focal_pass_tolerance: the BA bounds a focal per round, and pair
// poses from a focal far off start it far from the minimum. On return
// *total holds the last pass's factors.
bool FocalPasses(const std::vector<Camera>& intrinsics, const std::vector<NormalizedSequence>& seqs,
                 const SelfCalibrationOptions& o, const std::vector<int>& groups, const char* label,
                 std::vector<double>* total, SelfCalibrationResult* r, std::string* failure) {
  const size_t C = intrinsics.size();
  for (int pass = 1;; ++pass) {
    const std::vector<Camera> intr = WithFocalFactors(intrinsics, *total);
    const std::vector<NormalizedSequence> scaled = WithFocalFactors(seqs, *total, nullptr);
    SelfCalibrationResult rp;
    if (!CalibrateDefault(intr, scaled, o, &rp, failure, groups)) return pass > 1;  // keep the last that solved
    double moved = 0;
    std::vector<double> step(C, 1.0);
    for (size_t c = 0; c < C; ++c) {
      step[c] = rp.cameras[c].MeanFocal() / intr[c].MeanFocal();
      moved = std::max(moved, std::abs(step[c] - 1.0));
    }
    *r = std::move(rp);
    r->focal_passes = pass;
    for (size_t c = 0; c < C; ++c) (*total)[c] *= step[c];
    std::ostringstream os;
    os << "  focal pass " << pass << " (" << label << "): the largest focal change " << std::fixed
       << std::setprecision(2) << 100 * moved << "%";
    Log(o, os.str());
    if (moved <= o.focal_pass_tolerance || pass >= o.focal_max_passes) return true;
  }
}

bool EstimateGuessedFocals(const std::vector<Camera>& intrinsics, const std::vector<NormalizedSequence>& seqs,
                           const SelfCalibrationOptions& o, SelfCalibrationResult* result, std::string* failure) {
  const size_t C = intrinsics.size();
  const auto ts = Clock::now();
  std::vector<std::pair<double, double>> searched;
  const double g = SearchFocalFactor(intrinsics, seqs, o, &searched);
  std::vector<double> start(C, 1.0);
  for (size_t c = 0; c < C; ++c)
    if (intrinsics[c].focal_is_guess) start[c] = g;
  {
    std::ostringstream os;
    os << "  focal search: starting from the guessed focal lengths x " << g << " (" << Since(ts) << " s)";
    Log(o, os.str());
  }
  std::vector<int> per_camera(C);
  std::iota(per_camera.begin(), per_camera.end(), 0);
  const std::vector<int> shared = SharedFocalGroups(intrinsics);
  const bool any_shared = shared != per_camera;
  FocalModel model = o.focal_model;
  if (!any_shared) model = FocalModel::kPerCamera;

  const double min_conf = std::max(1e-9, o.pooling.min_confidence);
  const std::vector<std::vector<int64_t>> frames =
      SelectFrames(seqs, min_conf, o.ba_max_frames > 0 ? o.ba_max_frames : 1500, o.threads);
  std::vector<double> total = start;
  SelfCalibrationResult rs;
  double score_shared = std::numeric_limits<double>::infinity();
  if (model != FocalModel::kPerCamera) {
    if (!FocalPasses(intrinsics, seqs, o, shared, "one focal per camera model", &total, &rs, failure)) return false;
    score_shared = RigScorePx(rs.cameras, intrinsics, seqs, frames, min_conf, o.threads);
  }
  if (model == FocalModel::kShared) {
    *result = std::move(rs);
    result->focal_model_used = FocalModel::kShared;
  } else {
    SelfCalibrationResult rp;
    std::string pf;
    const bool ok = FocalPasses(intrinsics, seqs, o, per_camera, "one focal per camera", &total, &rp, &pf);
    const double score_pc = ok ? RigScorePx(rp.cameras, intrinsics, seqs, frames, min_conf, o.threads)
                               : std::numeric_limits<double>::infinity();
    if (model == FocalModel::kAuto) {
      std::ostringstream os;
      os << "  focal model: rig score " << std::fixed << std::setprecision(3) << score_shared
         << " px with one focal per camera model, " << score_pc << " px with one per camera";
      Log(o, os.str());
    }
    const bool take_pc = model == FocalModel::kPerCamera ||
                         (ok && score_pc < score_shared * (1.0 - o.focal_model_margin));
    if (take_pc) {
      if (!ok) {
        *failure = pf;
        return false;
      }
      *result = std::move(rp);
      result->focal_model_used = FocalModel::kPerCamera;
    } else {
      *result = std::move(rs);
      result->focal_model_used = FocalModel::kShared;
    }
    result->focal_score_shared_px = score_shared;
    result->focal_score_per_camera_px = score_pc;
  }
  result->focal_search = searched;
  result->focal_search_factor = g;
  result->timing.insert(result->timing.begin(), {"focal", Since(ts)});
  return true;
}

}  // namespace

namespace {

// The calibration of sequences already on one timeline.
bool CalibrateAligned(const std::vector<Camera>& intrinsics, const std::vector<NormalizedSequence>& seqs,
                      const SelfCalibrationOptions& options, const InputStats* input, SelfCalibrationResult* result,
                      std::string* failure) {
  const auto t0 = Clock::now();
  SelfCalibrationResult& r = *result;
  r = SelfCalibrationResult();
  if (!CheckUsable(intrinsics, seqs, options, failure)) return false;
  // A guessed focal is refined unless the caller said not to (the one place this is decided).
  SelfCalibrationOptions o = options;
  o.ba.refine_focal = o.ba.refine_focal || (o.refine_guessed_focal && AnyFocalGuess(intrinsics));
  // Guessed focal lengths: a starting factor from the search, then whole
  // solves from there (EstimateGuessedFocals).
  const bool search = o.method == CalibrationMethod::kDefault && o.ba_max_frames > 0 && o.ba.refine_focal &&
                      o.refine_guessed_focal && o.focal_search_steps > 0 && AnyFocalGuess(intrinsics);
  bool ok = false;
  if (!search) {
    ok = o.method == CalibrationMethod::kPaper ? CalibratePaper(intrinsics, seqs, o, &r, failure)
                                               : CalibrateDefault(intrinsics, seqs, o, &r, failure);
  } else {
    ok = EstimateGuessedFocals(intrinsics, seqs, o, &r, failure);
  }
  if (!ok) return false;
  r.focal_guess_px.clear();
  for (const Camera& c : intrinsics) r.focal_guess_px.push_back(c.focal_is_guess ? c.MeanFocal() : 0.0);
  if (input) r.input = *input;
  for (const Camera& c : r.cameras)
    TRIPOSE_REQUIRE(c.cam_from_world_R.allFinite() && c.cam_from_world_t.allFinite(), failure,
                    "calibration: camera '" << c.name << "' got a non-finite pose");
  r.focal_refined = o.method == CalibrationMethod::kDefault && o.ba_max_frames > 0 && o.ba.refine_focal;
  r.warnings = CalibrationWarnings(r, seqs, o);
  // Refined focal lengths are estimates now, not guesses.
  if (r.focal_refined)
    for (size_t c = 0; c < r.cameras.size(); ++c) {
      r.cameras[c].focal_estimated = r.cameras[c].focal_estimated || intrinsics[c].focal_is_guess;
      r.cameras[c].focal_is_guess = false;
    }
  r.seconds = Since(t0);
  return true;
}

}  // namespace

bool TrySelfCalibrateNormalized(const std::vector<Camera>& intrinsics, const std::vector<NormalizedSequence>& seqs,
                                const SelfCalibrationOptions& options, const InputStats* input,
                                SelfCalibrationResult* result, std::string* failure) {
  options.Check();
  const auto t0 = Clock::now();
  const int C = static_cast<int>(intrinsics.size());
  if (options.sync_mode == SyncMode::kNone || C < 2) return CalibrateAligned(intrinsics, seqs, options, input, result, failure);
  SyncResult sr;
  if (options.sync_mode == SyncMode::kGiven) {
    TRIPOSE_CHECK(static_cast<int>(options.sync_offsets_frames.size()) == C,
                  "calibration: " << options.sync_offsets_frames.size() << " time offsets for " << C << " cameras");
    sr.offset_frames = options.sync_offsets_frames;
    sr.determined.assign(C, 1);
    sr.subframe = true;
  } else {
    std::ostringstream os;
    os << "  time offsets: searching +-" << options.sync.max_offset_s << " s at " << options.sync.fps << " fps";
    Log(options, os.str());
    SyncOptions so = options.sync;
    so.threads = options.threads;
    so.min_confidence = std::max(so.min_confidence, options.pooling.min_confidence);
    sr = EstimateTimeOffsets(intrinsics, seqs, so);
    Log(options, "  " + sr.BriefReport());
  }
  std::vector<NormalizedSequence> shifted;
  const bool shift = sr.AnyOffset();
  if (shift) shifted = ShiftSequences(seqs, sr.offset_frames);
  if (!CalibrateAligned(intrinsics, shift ? shifted : seqs, options, input, result, failure)) return false;
  bool measured = false;
  for (int c = 1; c < C; ++c) measured = measured || (c < static_cast<int>(sr.determined.size()) && sr.determined[c]);
  if (options.sync_mode == SyncMode::kAuto && options.sync_subframe && measured) {
    // Sub-frame offsets with the rig (on sequences normalised with its focal
    // lengths), and the rig again from the shifted sequences, until the
    // offsets move by less than 0.05 frame (at most 3 times).
    SyncOptions so = options.sync;
    so.threads = options.threads;
    for (int iter = 0; iter < 3; ++iter) {
      std::vector<double> factor(C, 1.0);
      for (int c = 0; c < C; ++c) factor[c] = result->cameras[c].MeanFocal() / intrinsics[c].MeanFocal();
      const std::vector<double> before = sr.offset_frames;
      RefineSubframeOffsets(result->cameras, WithFocalFactors(seqs, factor, nullptr), so, &sr);
      double moved = 0;
      for (int c = 0; c < C; ++c) moved = std::max(moved, std::abs(sr.offset_frames[c] - before[c]));
      Log(options, "  sub-frame " + sr.BriefReport());
      if (moved < 0.05) break;
      SelfCalibrationResult again;
      std::string f2;
      if (!CalibrateAligned(intrinsics, ShiftSequences(seqs, sr.offset_frames), options, input, &again, &f2)) break;
      *result = std::move(again);
    }
  }
  for (int c = 0; c < C; ++c) result->cameras[c].time_offset_frames = sr.offset_frames[c];
  for (const std::string& w : sr.warnings) result->warnings.push_back(w);
  result->sync = sr;
  result->synced = true;
  result->timing.insert(result->timing.begin(), {"sync", sr.seconds});
  result->seconds = Since(t0);
  return true;
}

std::vector<std::string> CalibrationWarnings(const SelfCalibrationResult& r,
                                             const std::vector<NormalizedSequence>& seqs,
                                             const SelfCalibrationOptions& o) {
  std::vector<std::string> w;
  const int C = static_cast<int>(r.cameras.size());
  // Motion variety: frames where two cameras each see >= 8 keypoints.
  const double min_conf = std::max(o.pooling.min_confidence, 1e-9);
  int64_t frames_two = 0;
  for (const NormalizedSequence& s : seqs)
    for (int64_t f = 0; f < s.frames; ++f) {
      int views = 0;
      for (int c = 0; c < s.num_cameras; ++c) {
        int n = 0;
        for (int j = 0; j < kNumJoints; ++j) n += s.at(f, j, c).w >= min_conf;
        views += n >= 8;
      }
      frames_two += views >= 2;
    }
  if (frames_two < kMinVarietyFrames) {
    std::ostringstream os;
    os << "only " << frames_two << " frames have two usable views (fewer than " << kMinVarietyFrames
       << "): the camera poses rest on little motion and can be degrees off while the reprojection looks good; "
          "calibrate on a longer recording with varied motion (walk through the whole volume, move the arms)";
    w.push_back(os.str());
  }
  auto name = [&](int c) { return c < C ? r.cameras[c].name : std::to_string(c); };
  if (r.method == CalibrationMethod::kDefault && C >= 3) {
    const std::vector<double> camera_ratio = CameraInlierRatios(r);
    for (int c = 0; c < C; ++c) {
      std::vector<double> others;  // the pairs without camera c
      for (const PairPoseResult& p : r.pairs)
        if (p.num_correspondences > 0 && p.cam_a != c && p.cam_b != c)
          others.push_back(static_cast<double>(p.num_inliers) / p.num_correspondences);
      const double mean = camera_ratio[c];
      if (!std::isfinite(mean) || others.empty()) continue;
      const double ref = Median(others);
      if (mean < 0.8 * ref) {
        std::ostringstream os;
        os << std::fixed << std::setprecision(0) << "camera '" << name(c) << "': its pairs have a mean inlier ratio of "
           << 100 * mean << "% against a median of " << 100 * ref
           << "% for the other pairs: its keypoints may follow another person, or belong to another camera; check "
              "it before trusting this rig";
        w.push_back(os.str());
      }
    }
  }
  if (r.method == CalibrationMethod::kPaper) {
    for (const PaperPairAggregate& a : r.paper_pairs)
      if (a.frames_valid >= 10 && a.rotation_spread_deg > kMaxPaperSpreadDeg) {
        std::ostringstream os;
        os << std::fixed << std::setprecision(1) << "pair " << name(a.cam_a) << "-" << name(a.cam_b)
           << ": its per-frame relative rotations lie a median " << a.rotation_spread_deg
           << " deg from their mean: the frames disagree (noise, wrong detections) and the mean can be tens of "
              "degrees off; use --method default";
        w.push_back(os.str());
      }
    if (r.reproj_median_px > kMaxPaperReprojPx) {
      std::ostringstream os;
      os << std::fixed << std::setprecision(1) << "the rig reprojects the keypoints with a median error of "
         << r.reproj_median_px << " px (more than " << kMaxPaperReprojPx
         << "): the per-frame poses do not agree on one rig; use --method default";
      w.push_back(os.str());
    }
  }
  if (r.method == CalibrationMethod::kPaper)
    for (const PaperPairAggregate& a : r.paper_pairs)
      if (a.frames_valid > 0 && a.frames_valid < 10) {
        std::ostringstream os;
        os << "pair " << name(a.cam_a) << "-" << name(a.cam_b) << " was solved from only " << a.frames_valid
           << " frame(s) that pass the view filter: its relative pose can be tens of degrees off; use --method "
              "default";
        w.push_back(os.str());
      }
  for (const Camera& c : r.cameras)
    if (c.focal_is_guess && !r.focal_refined)
      w.push_back("camera '" + c.name +
                  "': its focal length is a guess (no calibration at import) and was not refined: rotations and "
                  "lengths can be degrees and percent off; leave focal refinement on (the default method) or import "
                  "with --calib or --focal");
  // The BA covariance (with the persistence inflation): an uncertain
  // estimated focal, an uncertain rotation, a camera far less certain than
  // the others.
  {
    const std::vector<double>& rs = r.ba.rotation_sigma_deg;
    const std::vector<double>& fs = r.ba.focal_sigma_rel;
    int worst_f = -1;
    for (int c = 0; c < C && c < static_cast<int>(fs.size()); ++c)
      if (r.focal_refined && c < static_cast<int>(r.focal_guess_px.size()) && r.focal_guess_px[c] > 0 &&
          std::isfinite(fs[c]) && fs[c] > kMaxFocalSigma && (worst_f < 0 || fs[c] > fs[worst_f]))
        worst_f = c;
    if (worst_f >= 0) {
      std::ostringstream os;
      os << std::fixed << std::setprecision(1) << "the focal lengths estimated from the keypoints are uncertain: camera '"
         << name(worst_f) << "' to +-" << 100 * fs[worst_f]
         << "% (1 sigma): too little motion or depth variety to tell focal from distance; calibrate on a longer "
            "recording that moves through the volume, or give the intrinsics (--calib, --focal)";
      w.push_back(os.str());
    }
    for (int c = 1; c < C && c < static_cast<int>(rs.size()); ++c) {
      if (!std::isfinite(rs[c])) continue;
      std::vector<double> others;
      for (int d = 1; d < C && d < static_cast<int>(rs.size()); ++d)
        if (d != c && std::isfinite(rs[d])) others.push_back(rs[d]);
      const double ref = others.empty() ? std::numeric_limits<double>::quiet_NaN() : Median(others);
      std::ostringstream os;
      os << std::fixed << std::setprecision(2);
      if (rs[c] > kMaxRotationSigmaDeg) {
        os << "camera '" << name(c) << "': its rotation is uncertain to +-" << rs[c]
           << " deg (1 sigma, bundle adjustment covariance): lengths and angles through it can be off by as much";
        w.push_back(os.str());
      } else if (std::isfinite(ref) && rs[c] > 3.0 * ref && rs[c] > 0.3) {
        os << "camera '" << name(c) << "': its rotation is uncertain to +-" << rs[c] << " deg against a median of "
           << ref << " deg for the others: it sees too little of the person, or its keypoints disagree";
        w.push_back(os.str());
      }
    }
    for (int c = 0; c < C && c < static_cast<int>(r.focal_pull.size()); ++c) {
      const double pull = r.focal_pull[c], sig = c < static_cast<int>(r.focal_pull_sigma.size())
                                                     ? r.focal_pull_sigma[c]
                                                     : std::numeric_limits<double>::quiet_NaN();
      if (!std::isfinite(pull) || !std::isfinite(sig)) continue;
      if (std::abs(pull) > std::max(kFocalPullMin, 3.0 * sig)) {
        std::ostringstream os;
        os << std::fixed << std::setprecision(1) << "camera '" << name(c) << "': the keypoints prefer a focal "
           << 100 * pull << "% " << (pull > 0 ? "longer" : "shorter") << " than the given "
           << r.cameras[c].MeanFocal() << " px (+-" << 100 * sig
           << "%, 1 sigma): the intrinsics may be wrong (another calibration, a zoomed lens); the rotations can be "
              "degrees off. Check them, or pass --refine-focal";
        w.push_back(os.str());
      }
    }
    if (C >= 1 && !rs.empty() && !std::isfinite(rs.back()) && r.ba.success)
      w.push_back("the bundle adjustment's covariance could not be computed (rank deficient): the rig is not fully "
                  "determined by these keypoints");
  }
  if (o.scale.bone_lengths_m.empty())
    w.push_back(
        "the metric scale comes from the H36M mean bone lengths: every length (and the camera distances) is off "
        "by this subject's size difference from that mean, often 5-15%; give --subject-height or --bone-lengths "
        "for a metric scale");
  return w;
}

SelfCalibrationResult SelfCalibrateNormalized(const std::vector<Camera>& intrinsics,
                                              const std::vector<NormalizedSequence>& seqs,
                                              const SelfCalibrationOptions& options, const InputStats* input) {
  SelfCalibrationResult r;
  std::string failure;
  if (!TrySelfCalibrateNormalized(intrinsics, seqs, options, input, &r, &failure)) throw Error(failure);
  return r;
}

SelfCalibrationResult SelfCalibrate(const std::vector<Camera>& intrinsics,
                                    const std::vector<MultiViewSequence>& sequences,
                                    const SelfCalibrationOptions& options) {
  options.Check();
  const auto t0 = Clock::now();
  InputStats input;
  const std::vector<NormalizedSequence> seqs = NormalizeSequences(intrinsics, sequences, &input, options.threads);
  const double t_norm = Since(t0);
  SelfCalibrationResult r = SelfCalibrateNormalized(intrinsics, seqs, options, &input);
  r.timing.insert(r.timing.begin(), {"normalize", t_norm});
  r.seconds = Since(t0);
  return r;
}

std::string SelfCalibrationResult::QualityTable() const {
  std::ostringstream os;
  const bool pooled = method == CalibrationMethod::kDefault;
  os << std::left << std::setw(20) << "camera" << std::right << std::setw(14) << (pooled ? "inlier ratio" : "")
     << std::setw(16) << "reproj med px" << std::setw(14) << "rot sigma deg" << std::setw(12) << "focal px"
     << std::setw(16) << "focal sigma %"
     << "\n";
  const std::vector<double> ratio = CameraInlierRatios(*this);
  auto cell = [&](const std::vector<double>& v, size_t c, double mul, int width, int prec) {
    if (c < v.size() && std::isfinite(v[c]))
      os << std::setw(width) << std::setprecision(prec) << mul * v[c];
    else
      os << std::setw(width) << "-";
  };
  for (size_t c = 0; c < cameras.size(); ++c) {
    os << std::left << std::setw(20) << cameras[c].name << std::right << std::fixed;
    if (pooled && std::isfinite(ratio[c])) {
      os << std::setw(13) << std::setprecision(1) << 100 * ratio[c] << "%";
    } else {
      os << std::setw(14) << "-";
    }
    os << std::setw(16) << std::setprecision(2)
       << (c < camera_reproj_median_px.size() ? camera_reproj_median_px[c] : 0.0);
    cell(ba.rotation_sigma_deg, c, 1.0, 14, 3);
    os << std::setw(12) << std::setprecision(1) << cameras[c].MeanFocal();
    if (focal_refined)
      cell(ba.focal_sigma_rel, c, 100.0, 16, 2);
    else
      os << std::setw(16) << "fixed";
    os << (cameras[c].focal_estimated ? "  (estimated)" : focal_refined ? "  (refined)" : "") << "\n";
  }
  return os.str();
}

Json SelfCalibrationResult::Summary() const {
  Json j;
  j["method"] = CalibrationMethodName(method);
  j["seconds"] = seconds;
  Json timing_j = Json::object();
  for (const auto& [k, v] : timing) timing_j[k] = v;
  j["timing_s"] = timing_j;
  j["input"] = {{"observations", input.observations},   {"present", input.present},
                {"non_finite", input.non_finite},       {"clamped_confidence", input.clamped_confidence},
                {"outside_image", input.outside_image}, {"present_per_camera", input.present_per_camera}};
  j["reprojection_px"] = {{"median", reproj_median_px}, {"p90", reproj_p90_px}};
  j["warnings"] = warnings;
  Json per_cam = Json::object();
  for (size_t c = 0; c < cameras.size() && c < camera_reproj_median_px.size(); ++c)
    per_cam[cameras[c].name] = camera_reproj_median_px[c];
  j["reprojection_median_px_per_camera"] = per_cam;
  Json pj = Json::array();
  for (const PairPoseResult& p : pairs) {
    Json q;
    q["cameras"] = {cameras[p.cam_a].name, cameras[p.cam_b].name};
    q["valid"] = p.valid;
    if (!p.valid) q["failure"] = p.failure;
    if (method == CalibrationMethod::kDefault) {
      q["correspondences"] = p.num_correspondences;
      q["inliers"] = p.num_inliers;
      q["inlier_ratio"] = p.num_correspondences ? static_cast<double>(p.num_inliers) / p.num_correspondences : 0.0;
      q["ransac_iterations"] = p.ransac_iterations;
      q["median_sampson_px"] = p.median_sampson_px;
      q["median_parallax_deg"] = p.median_parallax_deg;
      q["spread_ratio"] = p.spread_ratio;
    } else {
      q["frames_valid"] = p.num_inliers;
    }
    // The final rig's relative rotation and how far the pairwise estimate is from it.
    const Eigen::Matrix3d rel = cameras[p.cam_b].cam_from_world_R * cameras[p.cam_a].cam_from_world_R.transpose();
    q["rig_rotation_deg"] = RotationErrorDeg(Eigen::Matrix3d::Identity(), rel);
    q["R_b_from_a"] = Mat3Json(rel);
    if (p.valid) q["pair_vs_rig_deg"] = RotationErrorDeg(p.pose.R, rel);
    pj.push_back(q);
  }
  j["pairs"] = pj;
  if (method == CalibrationMethod::kPaper) {
    Json ap = Json::array();
    for (const PaperPairAggregate& a : paper_pairs)
      ap.push_back({{"cameras", {cameras[a.cam_a].name, cameras[a.cam_b].name}},
                    {"frames_valid", a.frames_valid},
                    {"rotation_spread_deg", a.rotation_spread_deg}});
    j["paper_pairs"] = ap;
  }
  j["spanning_tree_parent"] = tree_parent;
  if (method == CalibrationMethod::kDefault) {
    j["bundle_adjustment"] = {{"success", ba.success},
                              {"iterations", ba.iterations},
                              {"initial_cost", ba.initial_cost},
                              {"final_cost", ba.final_cost},
                              {"huber_px", ba.loss_px},
                              {"observations", ba.num_residuals},
                              {"points", ba.num_points},
                              {"frames", ba_frames},
                              {"observations_left_out", ba_observations_dropped},
                              {"termination", ba.termination},
                              {"seconds", ba.seconds},
                              {"covariance_seconds", ba.covariance_seconds},
                              {"uncertainty_inflation", uncertainty_inflation}};
    j["scale"] = {{"factor", scale.scale},
                  {"bones_used", scale.bones_used},
                  {"frames_used", scale.frames_used},
                  {"relative_mad", scale.ratio_mad},
                  {"relative_uncertainty", scale.relative_uncertainty},
                  {"prior", scale_source}};
  }
  Json focal = Json::object();
  for (const Camera& c : cameras) focal[c.name] = c.MeanFocal();
  j["focal_px"] = focal;
  j["focal_refined"] = focal_refined;
  {
    const std::vector<double> ratio = CameraInlierRatios(*this);
    Json pc = Json::object();
    for (size_t c = 0; c < cameras.size(); ++c)
      pc[cameras[c].name] = {
          {"inlier_ratio", std::isfinite(ratio[c]) ? Json(ratio[c]) : Json(nullptr)},
          {"reprojection_median_px", c < camera_reproj_median_px.size() ? camera_reproj_median_px[c] : 0.0},
          {"focal_px", cameras[c].MeanFocal()},
          {"focal_estimated", cameras[c].focal_estimated},
          {"focal_guess_px", c < focal_guess_px.size() && focal_guess_px[c] > 0 ? Json(focal_guess_px[c])
                                                                                : Json(nullptr)},
          {"rotation_sigma_deg", c < ba.rotation_sigma_deg.size() && std::isfinite(ba.rotation_sigma_deg[c])
                                     ? Json(ba.rotation_sigma_deg[c])
                                     : Json(nullptr)},
          {"focal_sigma_rel", c < ba.focal_sigma_rel.size() && std::isfinite(ba.focal_sigma_rel[c])
                                  ? Json(ba.focal_sigma_rel[c])
                                  : Json(nullptr)},
          {"given_focal_pull", c < focal_pull.size() && std::isfinite(focal_pull[c]) ? Json(focal_pull[c])
                                                                                     : Json(nullptr)},
          {"given_focal_pull_sigma", c < focal_pull_sigma.size() && std::isfinite(focal_pull_sigma[c])
                                         ? Json(focal_pull_sigma[c])
                                         : Json(nullptr)}};
    j["per_camera"] = pc;
  }
  if (synced) j["sync"] = sync.ToJson(cameras);
  if (!focal_search.empty()) {
    Json fs = Json::array();
    for (const auto& [k, v] : focal_search) fs.push_back({k, std::isfinite(v) ? Json(v) : Json(nullptr)});
    j["focal_estimation"] = {{"search", fs},
                             {"search_factor", focal_search_factor},
                             {"passes", focal_passes},
                             {"model", FocalModelName(focal_model_used)},
                             {"score_shared_px", std::isfinite(focal_score_shared_px) ? Json(focal_score_shared_px)
                                                                                      : Json(nullptr)},
                             {"score_per_camera_px", std::isfinite(focal_score_per_camera_px)
                                                         ? Json(focal_score_per_camera_px)
                                                         : Json(nullptr)}};
  }
  return j;
}

std::string SelfCalibrationResult::BriefReport() const {
  std::ostringstream os;
  os << "calibration (" << CalibrationMethodName(method) << "): " << cameras.size() << " cameras, reprojection median "
     << reproj_median_px << " px, p90 " << reproj_p90_px << " px";
  if (method == CalibrationMethod::kDefault) os << ", " << ba.BriefReport() << ", " << scale.BriefReport();
  os << ", " << seconds << " s";
  if (input.outside_image > 0)
    os << "; " << input.outside_image << " keypoints more than " << 100 * kOutsideImageMargin
       << "% of the image size outside the image were treated as missing";
  return os.str();
}

// ---------------------------------------------------------------- per frame

RigTriangulation PerFrameTriangulation(const std::vector<Camera>& intrinsics, const NormalizedSequence& seq,
                                       const SelfCalibrationOptions& options, const RigTriangulationOptions& tri) {
  options.Check();
  tri.Check();
  const int C = seq.num_cameras;
  TRIPOSE_CHECK(static_cast<int>(intrinsics.size()) == C,
                "per-frame calibration: " << intrinsics.size() << " cameras for a sequence with " << C);
  const int64_t F = seq.frames;
  RigTriangulation out = RigTriangulation::Empty(F);
  SelfCalibrationOptions o = options;
  o.method = CalibrationMethod::kDefault;
  o.threads = 1;
  o.log = nullptr;
  o.sync_mode = SyncMode::kNone;  // one frame has no time to align
  o.uncertainty = false;
  o.focal_search_steps = 0;
  o.pair.min_inliers = 10;
  o.pair.min_parallax_deg = std::min(o.pair.min_parallax_deg, 0.5);
  o.min_observations_per_camera = 1;
  o.ba_rounds = 1;
  o.scale.min_bones_per_frame = std::min(o.scale.min_bones_per_frame, 8);
  RigTriangulationOptions t1 = tri;
  t1.threads = 1;
  std::vector<int64_t> offered(static_cast<size_t>(F), 0);
  ParallelFor(F, std::max(1, options.threads), [&](int64_t f) {
    NormalizedSequence one;
    one.name = seq.name;
    one.frames = 1;
    one.num_cameras = C;
    one.obs.assign(seq.frame(f), seq.frame(f) + kNumJoints * C);
    for (const NormalizedObs& ob : one.obs) offered[f] += ob.w > 0 && ob.w >= tri.min_confidence;
    // Only cameras with >= 8 keypoints take part in this frame.
    std::vector<int> cams;
    for (int c = 0; c < C; ++c) {
      int n = 0;
      for (int j = 0; j < kNumJoints; ++j) n += one.at(0, j, c).w >= std::max(1e-9, o.pooling.min_confidence);
      if (n >= 8) cams.push_back(c);
    }
    // World = camera 0 of the frame: frames without camera 0 stay NaN.
    if (cams.size() < 2 || cams[0] != 0) return;
    NormalizedSequence sub;
    sub.name = seq.name;
    sub.frames = 1;
    sub.num_cameras = static_cast<int>(cams.size());
    sub.obs.resize(static_cast<size_t>(kNumJoints) * cams.size());
    std::vector<Camera> sub_cams;
    for (size_t k = 0; k < cams.size(); ++k) sub_cams.push_back(intrinsics[cams[k]]);
    for (int j = 0; j < kNumJoints; ++j)
      for (size_t k = 0; k < cams.size(); ++k) sub.at(0, j, static_cast<int>(k)) = one.at(0, j, cams[k]);
    SelfCalibrationResult r;
    std::string failure;
    // A frame that cannot be solved on its own stays NaN.
    if (!TrySelfCalibrateNormalized(sub_cams, {sub}, o, nullptr, &r, &failure)) return;
    const RigTriangulation t = TriangulateWithRig(r.cameras, sub, t1);
    for (int j = 0; j < kNumJoints; ++j) {
      for (int k = 0; k < 3; ++k) out.pose3d_world(f, j, k) = t.pose3d_world(0, j, k);
      out.quality_px[static_cast<size_t>(f) * kNumJoints + j] = t.quality_px[j];
      out.views_used[static_cast<size_t>(f) * kNumJoints + j] = t.views_used[j];
    }
  });
  int64_t total = 0;
  for (int64_t v : offered) total += v;
  out.stats = ComputeTriangulationStats(out.pose3d_world, out.quality_px, out.views_used, C, total);
  out.stats.method = "default (per frame)";
  return out;
}

}  // namespace tripose
