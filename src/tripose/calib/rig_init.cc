#include "tripose/calib/rig_init.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <sstream>
#include <unordered_map>

#include <Eigen/Cholesky>
#include <Eigen/QR>

#include "tripose/calib/parallel.h"
#include "tripose/core/error.h"
#include "tripose/core/statistics.h"
#include "tripose/geometry/rotation.h"
#include "tripose/geometry/triangulation.h"

namespace tripose {

void RigInitOptions::Check() const {
  TRIPOSE_CHECK(rotation_averaging_iterations >= 0,
                "RigInitOptions.rotation_averaging_iterations: expected >= 0, got " << rotation_averaging_iterations);
  TRIPOSE_CHECK(min_confidence >= 0 && min_confidence <= 1,
                "RigInitOptions.min_confidence: expected a value in [0, 1], got " << min_confidence);
  TRIPOSE_CHECK(std::isfinite(resection_huber_px) && resection_huber_px > 0,
                "RigInitOptions.resection_huber_px: expected a positive value, got " << resection_huber_px);
  TRIPOSE_CHECK(threads >= 1, "RigInitOptions.threads: expected >= 1, got " << threads);
}

bool AverageRotations(int C, const std::vector<PairPoseResult>& pairs, int iterations,
                      std::vector<Eigen::Matrix3d>* cam_from_world_R, std::vector<int>* tree_parent,
                      std::string* error) {
  // Maximum spanning tree (Prim from camera 0) on inlier counts.
  std::vector<const PairPoseResult*> edge(C * C, nullptr);
  for (const PairPoseResult& p : pairs)
    if (p.valid) {
      edge[p.cam_a * C + p.cam_b] = &p;
      edge[p.cam_b * C + p.cam_a] = &p;
    }
  // R of b from R of a along an edge: x_b = R_ab x_a  =>  R_b = R_ab R_a.
  auto relative = [&](int from, int to) -> Eigen::Matrix3d {
    const PairPoseResult* p = edge[from * C + to];
    return p->cam_a == from ? p->pose.R : Eigen::Matrix3d(p->pose.R.transpose());
  };
  std::vector<Eigen::Matrix3d> R(C, Eigen::Matrix3d::Identity());
  std::vector<int> parent(C, -1);
  std::vector<char> in_tree(C, 0);
  in_tree[0] = 1;
  for (int added = 1; added < C; ++added) {
    int best_from = -1, best_to = -1;
    int64_t best_w = -1;
    for (int a = 0; a < C; ++a) {
      if (!in_tree[a]) continue;
      for (int b = 0; b < C; ++b) {
        if (in_tree[b] || !edge[a * C + b]) continue;
        if (edge[a * C + b]->num_inliers > best_w) {
          best_w = edge[a * C + b]->num_inliers;
          best_from = a;
          best_to = b;
        }
      }
    }
    if (best_to < 0) {
      std::ostringstream os;
      os << "no valid camera pair connects camera(s)";
      for (int c = 0; c < C; ++c)
        if (!in_tree[c]) os << " " << c;
      os << " to camera 0";
      *error = os.str();
      return false;
    }
    in_tree[best_to] = 1;
    parent[best_to] = best_from;
    R[best_to] = relative(best_from, best_to) * R[best_from];
  }
  // Chordal L2 averaging sweeps (camera 0 fixed).
  for (int it = 0; it < iterations; ++it) {
    double change = 0;
    for (int c = 1; c < C; ++c) {
      Eigen::Matrix3d sum = Eigen::Matrix3d::Zero();
      for (int o = 0; o < C; ++o) {
        if (o == c || !edge[o * C + c]) continue;
        sum += static_cast<double>(edge[o * C + c]->num_inliers) * relative(o, c) * R[o];
      }
      const Eigen::Matrix3d next = ProjectToRotation(sum);
      change = std::max(change, RotationErrorDeg(next, R[c]));
      R[c] = next;
    }
    if (change < 1e-9) break;
  }
  *cam_from_world_R = R;
  *tree_parent = parent;
  return true;
}

std::vector<Eigen::Vector3d> PositionsFromRelativeTranslations(const std::vector<Eigen::Matrix3d>& R,
                                                               const std::vector<int>& pair_a,
                                                               const std::vector<int>& pair_b,
                                                               const std::vector<Eigen::Vector3d>& t_ab,
                                                               const std::vector<double>& weights) {
  const int C = static_cast<int>(R.size());
  TRIPOSE_CHECK(pair_a.size() == pair_b.size() && pair_a.size() == t_ab.size() && pair_a.size() == weights.size(),
                "PositionsFromRelativeTranslations: pair arrays differ in size");
  // Unknowns: the centres of cameras 1..C-1 (C_0 = 0).
  const int n = 3 * (C - 1);
  std::vector<Eigen::Vector3d> t(C, Eigen::Vector3d::Zero());
  if (n == 0) return t;
  Eigen::MatrixXd H = Eigen::MatrixXd::Zero(n, n);
  Eigen::VectorXd g = Eigen::VectorXd::Zero(n);
  for (size_t k = 0; k < pair_a.size(); ++k) {
    const int a = pair_a[k], b = pair_b[k];
    const double w = weights[k];
    if (!(w > 0)) continue;
    const Eigen::Vector3d d = R[b].transpose() * t_ab[k];  // C_a - C_b
    // Residual C_a - C_b - d; rows for the unknowns of a and b.
    for (int i = 0; i < 3; ++i) {
      if (a > 0) H(3 * (a - 1) + i, 3 * (a - 1) + i) += w;
      if (b > 0) H(3 * (b - 1) + i, 3 * (b - 1) + i) += w;
      if (a > 0 && b > 0) {
        H(3 * (a - 1) + i, 3 * (b - 1) + i) -= w;
        H(3 * (b - 1) + i, 3 * (a - 1) + i) -= w;
      }
      if (a > 0) g(3 * (a - 1) + i) += w * d[i];
      if (b > 0) g(3 * (b - 1) + i) -= w * d[i];
    }
  }
  const Eigen::VectorXd x = H.colPivHouseholderQr().solve(g);
  for (int c = 1; c < C; ++c) {
    const Eigen::Vector3d centre = x.segment<3>(3 * (c - 1));
    t[c] = -R[c] * centre;
  }
  return t;
}

namespace {

// Track: one (sequence, frame, joint) with its observations.
struct TrackRef {
  const NormalizedObs* obs;  // num_cameras entries
};

// Triangulates one track with the registered cameras (DLT + refinement).
bool TriangulateTrack(const NormalizedObs* obs, const std::vector<Camera>& cams, const std::vector<char>& registered,
                      double min_conf, std::vector<ViewObservation>* scratch, Eigen::Vector3d* X) {
  scratch->clear();
  for (size_t c = 0; c < cams.size(); ++c) {
    if (!registered[c] || obs[c].w < min_conf || obs[c].w <= 0) continue;
    ViewObservation v;
    v.P.leftCols<3>() = cams[c].cam_from_world_R;
    v.P.col(3) = cams[c].cam_from_world_t;
    v.x = Eigen::Vector2d(obs[c].x, obs[c].y);
    v.weight = obs[c].w;
    v.focal_px = cams[c].MeanFocal();
    scratch->push_back(v);
  }
  if (scratch->size() < 2) return false;
  TriangulationOptions to;
  to.ransac_over_views = scratch->size() >= 3;
  to.view_outlier_px = 20.0;
  const TriangulatedPoint p = TriangulateMultiView(*scratch, to);
  if (!p.valid) return false;
  *X = p.point_in_world;
  return true;
}

}  // namespace

RigInitResult InitializeRig(const std::vector<Camera>& intrinsics, const std::vector<PairPoseResult>& pairs,
                            const std::vector<NormalizedSequence>& sequences,
                            const std::vector<std::vector<int64_t>>& frames_by_sequence,
                            const RigInitOptions& options) {
  RigInitResult out;
  std::string failure;
  if (!TryInitializeRig(intrinsics, pairs, sequences, frames_by_sequence, options, &out, &failure))
    throw Error(failure);
  return out;
}

bool TryInitializeRig(const std::vector<Camera>& intrinsics, const std::vector<PairPoseResult>& pairs,
                      const std::vector<NormalizedSequence>& sequences,
                      const std::vector<std::vector<int64_t>>& frames_by_sequence, const RigInitOptions& options,
                      RigInitResult* result, std::string* failure) {
  options.Check();
  const int C = static_cast<int>(intrinsics.size());
  TRIPOSE_CHECK(C >= 2, "rig initialisation: need at least 2 cameras, got " << C);
  TRIPOSE_CHECK(frames_by_sequence.size() == sequences.size(),
                "rig initialisation: frames_by_sequence must have one entry per sequence");
  RigInitResult& out = *result;
  out = RigInitResult();
  out.cameras = intrinsics;
  std::vector<Eigen::Matrix3d> R;
  std::string error;
  TRIPOSE_REQUIRE(AverageRotations(C, pairs, options.rotation_averaging_iterations, &R, &out.tree_parent, &error),
                  failure, "calibration: " << error);
  for (int c = 0; c < C; ++c) {
    out.cameras[c].cam_from_world_R = R[c];
    out.cameras[c].cam_from_world_t.setZero();
  }
  out.resection_median_px.assign(C, 0.0);

  // The gauge camera: the tree child of camera 0 with most inliers.
  const PairPoseResult* gauge_pair = nullptr;
  for (const PairPoseResult& p : pairs)
    if (p.valid && p.cam_a == 0 && out.tree_parent[p.cam_b] == 0 &&
        (!gauge_pair || p.num_inliers > gauge_pair->num_inliers))
      gauge_pair = &p;
  TRIPOSE_REQUIRE(gauge_pair, failure, "calibration: camera 0 has no valid pair in the spanning tree");
  const int k = gauge_pair->cam_b;
  out.gauge_camera = k;
  // x_k = R_0k x_0 + t_0k with camera 0 at the origin: t_k = t_0k, but use the
  // averaged rotation's frame: C_k = -R_0k^T t_0k, t_k = -R_k C_k.
  const Eigen::Vector3d centre_k = -gauge_pair->pose.R.transpose() * gauge_pair->pose.t;
  out.cameras[k].cam_from_world_t = -R[k] * centre_k;

  std::vector<TrackRef> tracks;
  for (size_t s = 0; s < sequences.size(); ++s) {
    std::vector<int64_t> all;
    const std::vector<int64_t>* frames = &frames_by_sequence[s];
    if (frames->empty()) {
      all.resize(static_cast<size_t>(sequences[s].frames));
      std::iota(all.begin(), all.end(), 0);
      frames = &all;
    }
    for (int64_t f : *frames)
      for (int j = 0; j < kNumJoints; ++j) tracks.push_back({sequences[s].frame(f) + j * C});
  }

  std::vector<char> registered(C, 0);
  registered[0] = registered[k] = 1;
  // Cameras in breadth-first order of the tree.
  std::vector<int> order;
  for (int depth_pass = 0; depth_pass < C; ++depth_pass)
    for (int c = 0; c < C; ++c) {
      if (registered[c] || std::find(order.begin(), order.end(), c) != order.end()) continue;
      const int p = out.tree_parent[c];
      if (p >= 0 && (registered[p] || std::find(order.begin(), order.end(), p) != order.end())) order.push_back(c);
    }

  std::vector<Eigen::Vector3d> X(tracks.size());
  std::vector<char> has_X(tracks.size(), 0);
  // Every track on its own (chunks of 4096 on the threads).
  constexpr int64_t kChunk = 4096;
  const int64_t num_tracks = static_cast<int64_t>(tracks.size());
  auto triangulate_all = [&]() {
    ParallelFor((num_tracks + kChunk - 1) / kChunk, options.threads, [&](int64_t ci) {
      std::vector<ViewObservation> scratch;
      for (int64_t i = ci * kChunk; i < std::min(num_tracks, (ci + 1) * kChunk); ++i)
        has_X[i] = TriangulateTrack(tracks[i].obs, out.cameras, registered, options.min_confidence, &scratch, &X[i]);
    });
  };
  triangulate_all();

  for (int m : order) {
    // Resection with R_m known: for x = (u, v), p = R_m X:
    //   t_x - u t_z = u p_z - p_x,  t_y - v t_z = v p_z - p_y.
    const Eigen::Matrix3d& Rm = out.cameras[m].cam_from_world_R;
    const double f = out.cameras[m].MeanFocal();
    std::vector<Eigen::Vector3d> P;
    std::vector<Eigen::Vector2d> x;
    std::vector<double> w;
    for (size_t i = 0; i < tracks.size(); ++i) {
      const NormalizedObs& o = tracks[i].obs[m];
      if (!has_X[i] || o.w < options.min_confidence || o.w <= 0) continue;
      P.push_back(Rm * X[i]);
      x.emplace_back(o.x, o.y);
      w.push_back(o.w);
    }
    TRIPOSE_REQUIRE(P.size() >= 6, failure,
                    "calibration: camera '"
                        << out.cameras[m].name << "' shares only " << P.size()
                        << " triangulated keypoints with the cameras placed so far; cannot place it");
    std::vector<double> robust(P.size(), 1.0);
    Eigen::Vector3d t = Eigen::Vector3d::Zero();
    std::vector<double> err(P.size());
    for (int it = 0; it < 10; ++it) {
      Eigen::Matrix3d H = Eigen::Matrix3d::Zero();
      Eigen::Vector3d g = Eigen::Vector3d::Zero();
      for (size_t i = 0; i < P.size(); ++i) {
        // Divide the algebraic rows by the depth estimate so they are in
        // normalised image units (first iteration: the point depth alone).
        const double depth = std::max(1e-6, std::abs(P[i].z() + (it ? t.z() : 0.0)));
        const double wi = w[i] * robust[i] / (depth * depth);
        const Eigen::Vector3d r0(1, 0, -x[i].x()), r1(0, 1, -x[i].y());
        const double b0 = x[i].x() * P[i].z() - P[i].x(), b1 = x[i].y() * P[i].z() - P[i].y();
        H += wi * (r0 * r0.transpose() + r1 * r1.transpose());
        g += wi * (r0 * b0 + r1 * b1);
      }
      t = H.ldlt().solve(g);
      for (size_t i = 0; i < P.size(); ++i) {
        const Eigen::Vector3d q = P[i] + t;
        err[i] = q.z() > 0 ? (Eigen::Vector2d(q.x() / q.z(), q.y() / q.z()) - x[i]).norm() * f : 1e9;
        robust[i] = err[i] <= options.resection_huber_px ? 1.0 : options.resection_huber_px / err[i];
      }
    }
    TRIPOSE_REQUIRE(t.allFinite(), failure,
                    "calibration: the resection of camera '" << out.cameras[m].name << "' failed");
    out.cameras[m].cam_from_world_t = t;
    out.resection_median_px[m] = err.empty() ? 0.0 : Median(err);
    registered[m] = 1;
    triangulate_all();
  }
  return true;
}

}  // namespace tripose
