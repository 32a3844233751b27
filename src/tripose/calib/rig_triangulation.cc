#include "tripose/calib/rig_triangulation.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <iomanip>
#include <limits>
#include <sstream>
#include <thread>

#include "tripose/calib/parallel.h"
#include "tripose/calib/sync.h"
#include "tripose/core/error.h"
#include "tripose/core/statistics.h"
#include "tripose/geometry/triangulation.h"

namespace tripose {

void RigTriangulationOptions::Check() const {
  triangulation.Check();
  TRIPOSE_CHECK(min_confidence >= 0 && min_confidence <= 1,
                "RigTriangulationOptions.min_confidence: expected a value in [0, 1], got " << min_confidence);
  TRIPOSE_CHECK(threads >= 1, "RigTriangulationOptions.threads: expected >= 1, got " << threads);
  TRIPOSE_CHECK(std::isfinite(view_outlier_sigmas) && view_outlier_sigmas > 0,
                "RigTriangulationOptions.view_outlier_sigmas: expected a positive number, got " << view_outlier_sigmas);
  TRIPOSE_CHECK(fill_gap_frames >= 0 && fill_gap_frames <= 1000,
                "RigTriangulationOptions.fill_gap_frames: expected 0..1000, got " << fill_gap_frames);
}

int64_t FillShortGaps(int max_gap, RigTriangulation* tri) {
  JointArray& p = tri->pose3d_world;
  const int64_t F = p.frames;
  auto present = [&](int64_t f, int j) {
    return std::isfinite(p(f, j, 0)) && std::isfinite(p(f, j, 1)) && std::isfinite(p(f, j, 2));
  };
  auto complete = [&] {
    int64_t n = 0;
    for (int64_t f = 0; f < F; ++f) {
      bool all = true;
      for (int j = 0; j < kNumJoints && all; ++j) all = present(f, j);
      n += all;
    }
    return n;
  };
  tri->stats.frames_complete_triangulated = complete();
  int64_t filled = 0;
  // One pass over the frames with every joint's last present frame (the
  // joints are independent; a fill writes only frames before f, which are
  // never read again), instead of one strided pass over the array per joint.
  if (max_gap > 0) {
    std::array<int64_t, kNumJoints> last;  // last present frame per joint
    last.fill(-1);
    for (int64_t f = 0; f < F; ++f)
      for (int j = 0; j < kNumJoints; ++j) {
        if (!present(f, j)) continue;
        const int64_t l = last[j];
        const int64_t gap = l >= 0 ? f - l - 1 : 0;
        if (gap > 0 && gap <= max_gap)
          for (int64_t g = l + 1; g < f; ++g) {
            const double a = static_cast<double>(g - l) / static_cast<double>(f - l);
            for (int k = 0; k < 3; ++k) p(g, j, k) = static_cast<float>((1 - a) * p(l, j, k) + a * p(f, j, k));
            ++filled;
          }
        last[j] = f;
      }
  }
  tri->stats.joints_interpolated = filled;
  tri->stats.frames_complete = complete();
  tri->stats.coverage = F > 0 ? static_cast<double>(tri->stats.frames_complete) / F : 0.0;
  return filled;
}

RigTriangulation RigTriangulation::Empty(int64_t frames) {
  const float nanf = std::numeric_limits<float>::quiet_NaN();
  RigTriangulation out;
  out.pose3d_world = JointArray(frames, kNumJoints, 3, nanf);
  out.quality_px.assign(static_cast<size_t>(frames) * kNumJoints, nanf);
  out.views_used.assign(static_cast<size_t>(frames) * kNumJoints, 0);
  return out;
}

Json RigTriangulationStats::ToJson() const {
  Json j;
  j["method"] = method;
  j["frames"] = frames;
  j["frames_complete"] = frames_complete;
  j["frames_complete_triangulated"] = frames_complete_triangulated;
  j["joints_interpolated"] = joints_interpolated;
  j["coverage"] = coverage;
  j["joints"] = joints;
  j["joints_triangulated"] = joints_triangulated;
  j["joint_coverage"] = joint_coverage;
  j["views_used_histogram"] = views_used_histogram;
  j["views_rejected"] = views_rejected;
  j["reprojection_px"] = {{"median", reproj_median_px}, {"p90", reproj_p90_px}, {"mean", reproj_mean_px}};
  j["view_outlier_px"] = view_outlier_px;
  j["view_outlier"] = view_outlier_auto ? "auto" : "fixed";
  j["noise_sigma_px"] = std::isfinite(noise_sigma_px) ? Json(noise_sigma_px) : Json(nullptr);
  if (!camera_offered.empty()) {
    j["camera_keypoints_offered"] = camera_offered;
    j["camera_keypoints_used"] = camera_used;
  }
  return j;
}

std::string RigTriangulationStats::BriefReport() const {
  std::ostringstream os;
  os << frames << " frames, coverage " << 100.0 * coverage << "% complete poses (" << 100.0 * joint_coverage
     << "% joints), reprojection median " << reproj_median_px << " px, p90 " << reproj_p90_px << " px; view outlier "
     << view_outlier_px << " px";
  if (view_outlier_auto) {
    os << " (auto";
    if (std::isfinite(noise_sigma_px)) os << ", noise sigma " << noise_sigma_px << " px";
    os << ")";
  }
  if (joints_interpolated > 0)
    os << "; " << joints_interpolated << " joints interpolated over short gaps (" << frames_complete_triangulated
       << " frames complete before)";
  os << "; views used:";
  for (size_t k = 0; k < views_used_histogram.size(); ++k)
    if (views_used_histogram[k] > 0) os << " " << k << ":" << views_used_histogram[k];
  return os.str();
}

RigTriangulationStats ComputeTriangulationStats(const JointArray& pose3d, const std::vector<float>& quality_px,
                                                const std::vector<uint8_t>& views_used, int num_cameras,
                                                int64_t views_offered) {
  RigTriangulationStats st;
  st.frames = pose3d.frames;
  st.joints = pose3d.frames * kNumJoints;
  st.views_used_histogram.assign(static_cast<size_t>(num_cameras) + 1, 0);
  std::vector<double> q;  // the floats, exactly
  q.reserve(quality_px.size());
  double sum = 0;
  int64_t used_views = 0;
  for (int64_t f = 0; f < pose3d.frames; ++f) {
    bool complete = true;
    for (int j = 0; j < kNumJoints; ++j) {
      const size_t idx = static_cast<size_t>(f) * kNumJoints + j;
      const bool ok =
          std::isfinite(pose3d(f, j, 0)) && std::isfinite(pose3d(f, j, 1)) && std::isfinite(pose3d(f, j, 2));
      if (!ok) {
        complete = false;
        continue;
      }
      ++st.joints_triangulated;
      const int v = std::min<int>(views_used[idx], num_cameras);
      ++st.views_used_histogram[v];
      used_views += views_used[idx];
      if (std::isfinite(quality_px[idx])) {
        q.push_back(quality_px[idx]);
        sum += quality_px[idx];
      }
    }
    st.frames_complete += complete;
  }
  st.views_rejected = std::max<int64_t>(0, views_offered - used_views);
  st.coverage = st.frames ? static_cast<double>(st.frames_complete) / st.frames : 0.0;
  st.frames_complete_triangulated = st.frames_complete;
  st.joint_coverage = st.joints ? static_cast<double>(st.joints_triangulated) / st.joints : 0.0;
  if (!q.empty()) {
    st.reproj_mean_px = sum / q.size();
    st.reproj_p90_px = Quantile(q, 0.9);
    st.reproj_median_px = Quantile(std::move(q), 0.5);
  }
  return st;
}

namespace {

// The rig as the triangulator sees it, and the views of one joint.
struct RigViews {
  std::vector<Eigen::Matrix<double, 3, 4>> P;  // [R|t] per camera (normalised coordinates)
  std::vector<double> focal;                   // mean focal per camera, px
  explicit RigViews(const std::vector<Camera>& rig) : P(rig.size()), focal(rig.size()) {
    for (size_t c = 0; c < rig.size(); ++c) {
      P[c].leftCols<3>() = rig[c].cam_from_world_R;
      P[c].col(3) = rig[c].cam_from_world_t;
      focal[c] = rig[c].MeanFocal();
    }
  }
  // The observations of joint j in frame f with confidence > 0 and >= min_confidence
  // (cam_of, when given, receives their cameras).
  void Collect(const NormalizedSequence& seq, int64_t f, int j, double min_confidence,
               std::vector<ViewObservation>* views, std::vector<int>* cam_of = nullptr) const {
    views->clear();
    if (cam_of) cam_of->clear();
    for (int c = 0; c < seq.num_cameras; ++c) {
      const NormalizedObs& o = seq.at(f, j, c);
      if (!(o.w > 0) || o.w < min_confidence) continue;
      ViewObservation v;
      v.P = P[c];
      v.x = Eigen::Vector2d(o.x, o.y);
      v.weight = o.w;
      v.focal_px = focal[c];
      views->push_back(v);
      if (cam_of) cam_of->push_back(c);
    }
  }
};

}  // namespace

RigTriangulation TriangulateWithRig(const std::vector<Camera>& rig, const NormalizedSequence& seq,
                                    const RigTriangulationOptions& options) {
  options.Check();
  const int C = seq.num_cameras;
  TRIPOSE_CHECK(static_cast<int>(rig.size()) == C,
                "triangulation: the rig has " << rig.size() << " cameras, sequence '" << seq.name << "' has " << C);
  TRIPOSE_CHECK(C <= 32, "triangulation: at most 32 cameras are supported, got " << C);
  const int64_t F = seq.frames;
  RigTriangulation out = RigTriangulation::Empty(F);
  const RigViews rv(rig);
  TriangulationOptions topt = options.triangulation;
  double noise_sigma = std::numeric_limits<double>::quiet_NaN();
  if (options.auto_view_outlier) {
    noise_sigma = EstimateKeypointNoisePx(rig, seq, options);
    if (std::isfinite(noise_sigma))
      topt.view_outlier_px = std::max(topt.view_outlier_px, options.view_outlier_sigmas * noise_sigma);
  }
  // Frames in chunks of at least 32 (at most 64 chunks), taken by the
  // threads as they come: every joint stands alone and the counts are sums
  // of integers, so nothing depends on the scheduling or the thread count.
  const int nc = static_cast<int>(std::max<int64_t>(1, std::min<int64_t>(64, F / 32)));
  const int nt = std::max(1, std::min(options.threads, nc));
  std::vector<int64_t> offered(nc, 0);
  std::vector<std::vector<int64_t>> cam_offered(nc, std::vector<int64_t>(C, 0)), cam_used = cam_offered;
  auto worker = [&](int chunk) {
    std::vector<ViewObservation> views;
    views.reserve(C);
    std::vector<int> cam_of;
    cam_of.reserve(C);
    const int64_t begin = F * chunk / nc, end = F * (chunk + 1) / nc;
    for (int64_t f = begin; f < end; ++f)
      for (int j = 0; j < kNumJoints; ++j) {
        rv.Collect(seq, f, j, options.min_confidence, &views, &cam_of);
        offered[chunk] += static_cast<int64_t>(views.size());
        if (static_cast<int>(views.size()) < topt.min_views) continue;
        const TriangulatedPoint tp = TriangulateMultiView(views, topt);
        if (!tp.valid) continue;
        // Only joints that were triangulated count: a joint seen by too few
        // views says nothing about any one camera.
        for (size_t i = 0; i < cam_of.size(); ++i) {
          ++cam_offered[chunk][cam_of[i]];
          cam_used[chunk][cam_of[i]] += (tp.views_used_mask >> i) & 1u;
        }
        float* p = out.pose3d_world.at(f, j);
        for (int k = 0; k < 3; ++k) p[k] = static_cast<float>(tp.point_in_world[k]);
        const size_t idx = static_cast<size_t>(f) * kNumJoints + j;
        out.quality_px[idx] = static_cast<float>(tp.mean_reproj_px);
        out.views_used[idx] = static_cast<uint8_t>(__builtin_popcount(tp.views_used_mask));
      }
  };
  // An exception in a worker is rethrown here.
  ParallelFor(nc, nt, [&](int64_t chunk) { worker(static_cast<int>(chunk)); });
  int64_t total_offered = 0;
  for (int64_t o : offered) total_offered += o;
  out.stats = ComputeTriangulationStats(out.pose3d_world, out.quality_px, out.views_used, C, total_offered);
  out.stats.method = "default";
  out.stats.view_outlier_px = topt.view_outlier_px;
  out.stats.view_outlier_auto = options.auto_view_outlier;
  out.stats.noise_sigma_px = noise_sigma;
  out.stats.camera_offered.assign(C, 0);
  out.stats.camera_used.assign(C, 0);
  for (int t = 0; t < nc; ++t)
    for (int c = 0; c < C; ++c) {
      out.stats.camera_offered[c] += cam_offered[t][c];
      out.stats.camera_used[c] += cam_used[t][c];
    }
  FillShortGaps(options.fill_gap_frames, &out);
  return out;
}

std::vector<std::string> TriangulationWarnings(const std::vector<std::string>& names,
                                               const std::vector<int64_t>& offered, const std::vector<int64_t>& used,
                                               int64_t frames, int64_t frames_complete) {
  TRIPOSE_CHECK(offered.size() == names.size() && used.size() == names.size(),
                "TriangulationWarnings: one count per camera expected");
  std::vector<std::string> w;
  const size_t C = names.size();
  std::vector<double> rejected(C, std::numeric_limits<double>::quiet_NaN());
  for (size_t c = 0; c < C; ++c)
    if (offered[c] > 0) rejected[c] = 1.0 - static_cast<double>(used[c]) / offered[c];
  for (size_t c = 0; c < C; ++c) {
    if (!std::isfinite(rejected[c])) continue;
    std::vector<double> others;
    for (size_t k = 0; k < C; ++k)
      if (k != c) others.push_back(rejected[k]);
    const double ref = Median(others);  // non-finite left out
    if (!std::isfinite(ref)) continue;
    if (rejected[c] > 0.10 && rejected[c] > 3.0 * ref) {
      std::ostringstream os;
      os << std::fixed << std::setprecision(1) << "camera '" << names[c] << "': " << 100 * rejected[c]
         << "% of its keypoints were rejected as outliers, against a median of " << 100 * ref
         << "% for the other cameras: a wrong camera model, a time offset, or keypoints of another person?";
      w.push_back(os.str());
    }
  }
  if (frames > 0 && frames_complete * 2 < frames) {
    std::ostringstream os;
    os << std::fixed << std::setprecision(1) << "only " << 100.0 * frames_complete / frames
       << "% of the frames have a complete pose";
    w.push_back(os.str());
  }
  return w;
}

double EstimateKeypointNoisePx(const std::vector<Camera>& rig, const NormalizedSequence& seq,
                               const RigTriangulationOptions& options, int64_t* residuals) {
  options.Check();
  const int C = seq.num_cameras;
  TRIPOSE_CHECK(static_cast<int>(rig.size()) == C,
                "noise estimate: the rig has " << rig.size() << " cameras, sequence '" << seq.name << "' has " << C);
  const int64_t F = seq.frames;
  const int64_t stride = std::max<int64_t>(1, F / 2000);
  const RigViews rv(rig);
  // Every sampled joint with >= 3 views.
  std::vector<std::vector<ViewObservation>> points;
  std::vector<ViewObservation> views;
  for (int64_t f = 0; f < F; f += stride)
    for (int j = 0; j < kNumJoints; ++j) {
      rv.Collect(seq, f, j, options.min_confidence, &views);
      if (views.size() >= 3) points.push_back(views);
    }
  // Residual components of every view at X, scaled for the degrees of
  // freedom the point takes from the n views that made it.
  auto add = [](const std::vector<ViewObservation>& views, const Eigen::Vector3d& X, int n, std::vector<double>* out) {
    const double dof = std::sqrt(2.0 * n / (2.0 * n - 3.0));
    for (const ViewObservation& v : views)
      if ((v.P.leftCols<3>() * X + v.P.col(3)).z() <= 0) return;
    for (const ViewObservation& v : views) {
      const Eigen::Vector3d q = v.P.leftCols<3>() * X + v.P.col(3);
      const Eigen::Vector2d r = (v.x - q.head<2>() / q.z()) * v.focal_px * dof;
      out->push_back(std::abs(r.x()));
      out->push_back(std::abs(r.y()));
    }
  };
  // One pass over the points, in chunks on the threads; the components in
  // the points' order whatever the thread count.
  constexpr int64_t kChunk = 1024;
  const int64_t num_points = static_cast<int64_t>(points.size());
  std::vector<double> comps;
  auto pass = [&](auto&& one_point) {
    std::vector<std::vector<double>> part(static_cast<size_t>((num_points + kChunk - 1) / kChunk));
    ParallelFor(static_cast<int64_t>(part.size()), options.threads, [&](int64_t ci) {
      for (int64_t i = ci * kChunk; i < std::min(num_points, (ci + 1) * kChunk); ++i) one_point(points[i], &part[ci]);
    });
    comps.clear();
    for (const auto& p : part) comps.insert(comps.end(), p.begin(), p.end());
  };
  // Pass 1: the all-view weighted DLT (a wrong detection pulls the point and
  // inflates its views' residuals). Pass 2: the robust point (view RANSAC at
  // 3 pass-1 sigmas), so the residuals of the good views are their noise;
  // the wrong ones are a minority that the median ignores.
  pass([&](const std::vector<ViewObservation>& views, std::vector<double>* out) {
    Eigen::Vector3d X;
    if (TriangulateDLT(views, &X)) add(views, X, static_cast<int>(views.size()), out);
  });
  if (comps.size() >= 20) {
    const double sigma0 = RobustSigmaOfAbs(comps);
    TriangulationOptions to = options.triangulation;
    to.ransac_over_views = true;
    to.view_outlier_px = std::max(1.0, 3.0 * sigma0);
    to.min_views = 3;
    pass([&](const std::vector<ViewObservation>& views, std::vector<double>* out) {
      const TriangulatedPoint tp = TriangulateMultiView(views, to);
      if (tp.valid) add(views, tp.point_in_world, __builtin_popcount(tp.views_used_mask), out);
    });
  }
  if (residuals) *residuals = static_cast<int64_t>(comps.size());
  if (comps.size() < 20) return std::numeric_limits<double>::quiet_NaN();
  return RobustSigmaOfAbs(std::move(comps));
}

RigTriangulation TriangulateSequence(const std::vector<Camera>& rig, const MultiViewSequence& sequence,
                                     const RigTriangulationOptions& options, InputStats* input) {
  const std::vector<NormalizedSequence> norm = NormalizeSequences(rig, {sequence}, input);
  return TriangulateWithRig(rig, norm.front(), options);
}

JointArray TriangulateKeypoints(const std::vector<Camera>& rig, const std::vector<JointArray>& kp_px,
                                const RigTriangulationOptions& options, std::vector<RigTriangulationStats>* stats) {
  TRIPOSE_CHECK(!kp_px.empty() && kp_px.size() == rig.size(),
                "TriangulateKeypoints: one keypoint array per camera (" << rig.size() << "), got " << kp_px.size());
  const int64_t frames = kp_px[0].frames;
  const int k = kp_px[0].joints;
  for (const JointArray& a : kp_px)
    TRIPOSE_CHECK(a.frames == frames && a.joints == k && a.channels == 3 && k >= 1,
                  "TriangulateKeypoints: every camera's keypoints must be (" << frames << "," << k << ",3)");
  JointArray out(frames, k, 3, std::numeric_limits<float>::quiet_NaN());
  if (stats) stats->clear();
  for (int b0 = 0; b0 < k; b0 += kNumJoints) {
    MultiViewSequence block;
    block.name = "keypoints " + std::to_string(b0);
    for (const JointArray& a : kp_px) {
      JointArray q(frames, kNumJoints, 3, std::numeric_limits<float>::quiet_NaN());
      for (int64_t f = 0; f < frames; ++f)
        for (int j = 0; j < kNumJoints; ++j) {
          float* d = q.at(f, j);
          if (b0 + j < k) {
            const float* src = a.at(f, b0 + j);
            d[0] = src[0];
            d[1] = src[1];
            d[2] = src[2];
          } else {
            d[2] = 0.f;
          }
        }
      block.kp2d_px.push_back(std::move(q));
    }
    std::vector<MultiViewSequence> on_rig = OnRigTimeline(rig, {std::move(block)});
    RigTriangulation t = TriangulateSequence(rig, on_rig[0], options);
    for (int64_t f = 0; f < frames; ++f)
      for (int j = 0; j < kNumJoints && b0 + j < k; ++j) {
        const float* p = t.pose3d_world.at(f, j);
        float* d = out.at(f, b0 + j);
        d[0] = p[0];
        d[1] = p[1];
        d[2] = p[2];
      }
    if (stats) stats->push_back(t.stats);
  }
  return out;
}

}  // namespace tripose
