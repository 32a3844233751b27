#include "tripose/calib/bundle_adjustment.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <limits>
#include <memory>
#include <sstream>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/LU>

#include "tripose/calib/parallel.h"
#include "tripose/core/error.h"
#include "tripose/core/statistics.h"
#include "tripose/geometry/rotation.h"

namespace tripose {

void BundleAdjustmentOptions::Check() const {
  TRIPOSE_CHECK(std::isfinite(camera_tolerance) && camera_tolerance >= 0,
                "BundleAdjustmentOptions.camera_tolerance: expected a finite value >= 0, got " << camera_tolerance);
  TRIPOSE_CHECK(std::isfinite(loss_px) && loss_px >= 0,
                "BundleAdjustmentOptions.loss_px: expected >= 0 (0: automatic), got " << loss_px);
  TRIPOSE_CHECK(max_iterations >= 1, "BundleAdjustmentOptions.max_iterations: expected >= 1, got " << max_iterations);
  TRIPOSE_CHECK(function_tolerance > 0 && function_tolerance < 1,
                "BundleAdjustmentOptions.function_tolerance: expected a value in (0, 1), got " << function_tolerance);
  TRIPOSE_CHECK(max_seconds > 0, "BundleAdjustmentOptions.max_seconds: expected > 0, got " << max_seconds);
  TRIPOSE_CHECK(threads >= 1, "BundleAdjustmentOptions.threads: expected >= 1, got " << threads);
  TRIPOSE_CHECK(std::isfinite(focal_scale_min) && std::isfinite(focal_scale_max) && focal_scale_min > 0 &&
                    focal_scale_min <= 1 && focal_scale_max >= 1,
                "BundleAdjustmentOptions.focal_scale_min/max: expected 0 < min <= 1 <= max, got "
                    << focal_scale_min << ", " << focal_scale_max);
}

std::string BundleAdjustmentSummary::BriefReport() const {
  std::ostringstream os;
  os << "bundle adjustment "
     << (!success                          ? "failed"
         : termination == "NO_CONVERGENCE" ? "stopped at its iteration or time limit"
         : stopped_by_camera_tolerance     ? "converged (the cameras settled)"
                                           : "converged")
     << " (" << termination << (stopped_by_camera_tolerance ? ", cameras settled" : "")
     << "): " << iterations << " iterations, cost " << initial_cost << " -> " << final_cost << ", " << num_residuals
     << " observations, " << num_points << " points, Huber " << loss_px << " px, " << seconds << " s (Jacobians "
     << jacobian_seconds << " s, linear solver " << linear_solver_seconds << " s)";
  return os.str();
}

namespace {

// Pixel projection with the camera's Brown distortion (camera.h), focal
// scaled by `s`, and its Jacobians: with p = R X + t (camera frame),
//   d uv / d p (2x3), d uv / d s (2).
// Behind or at the camera the depth is clamped to 1e-6 (the residual stays
// finite and large; nothing pulls along the depth there).
struct ProjectionModel {
  double fx, fy, skew, cx, cy;
  double k1, k2, p1, p2, k3;
  explicit ProjectionModel(const Camera& c)
      : fx(c.K(0, 0)), fy(c.K(1, 1)), skew(c.K(0, 1)), cx(c.K(0, 2)), cy(c.K(1, 2)), k1(c.dist[0]), k2(c.dist[1]),
        p1(c.dist[2]), p2(c.dist[3]), k3(c.dist[4]) {}

  void Project(const Eigen::Vector3d& p, double s, Eigen::Vector2d* uv, Eigen::Matrix<double, 2, 3>* d_p,
               Eigen::Vector2d* d_s) const {
    const bool clamped = !(p.z() > 1e-6);
    const double z = clamped ? 1e-6 : p.z();
    const double iz = 1.0 / z;
    const double x = p.x() * iz, y = p.y() * iz;
    const double r2 = x * x + y * y;
    const double radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
    const double xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x);
    const double yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y;
    (*uv)(0) = s * (fx * xd + skew * yd) + cx;
    (*uv)(1) = s * fy * yd + cy;
    if (!d_p) return;
    const double dr = k1 + r2 * (2 * k2 + 3 * k3 * r2);  // d radial / d r2
    const double dxd_dx = radial + 2 * x * x * dr + 2 * p1 * y + 6 * p2 * x;
    const double dxd_dy = 2 * x * y * dr + 2 * p1 * x + 2 * p2 * y;
    const double dyd_dx = dxd_dy;
    const double dyd_dy = radial + 2 * y * y * dr + 6 * p1 * y + 2 * p2 * x;
    // d uv / d (x, y)
    const double a00 = s * (fx * dxd_dx + skew * dyd_dx), a01 = s * (fx * dxd_dy + skew * dyd_dy);
    const double a10 = s * fy * dyd_dx, a11 = s * fy * dyd_dy;
    // d (x, y) / d p = [1/z 0 -x/z; 0 1/z -y/z] (no depth term when clamped)
    const double xz = clamped ? 0.0 : -x * iz, yz = clamped ? 0.0 : -y * iz;
    *d_p << a00 * iz, a01 * iz, a00 * xz + a01 * yz, a10 * iz, a11 * iz, a10 * xz + a11 * yz;
    *d_s << fx * xd + skew * yd, fy * yd;
  }
};

Eigen::Matrix3d Hat(const Eigen::Vector3d& v) {
  Eigen::Matrix3d m;
  m << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return m;
}

// Huber on the squared norm s of a 2-residual (Ceres' HuberLoss): rho(s) =
// s inside, 2 d sqrt(s) - d^2 outside; the cost is 0.5 sum rho.
inline double HuberRho(double s, double d2, double d) { return s <= d2 ? s : 2.0 * d * std::sqrt(s) - d2; }
inline double HuberWeight(double s, double d2, double d) { return s <= d2 ? 1.0 : d / std::sqrt(s); }

constexpr int kMaxCamParams = 7;  // a pose (6, or 5 on the gauge sphere) and a focal scale

// One observation linearised at the current parameters, rows scaled by
// sqrt(IRLS weight * confidence): r (2), J wrt its point (2x3) and wrt its
// camera's free parameters (2 x n, global indices idx[0..n)).
struct LinearObs {
  Eigen::Vector2d r;
  Eigen::Matrix<double, 2, 3> jp;
  Eigen::Matrix<double, 2, kMaxCamParams> jc;
  int idx[kMaxCamParams];
  int n = 0;
};

}  // namespace

std::vector<double> ReprojectionErrorsPx(const BAProblem& problem) {
  std::vector<double> out(problem.observations.size());
  for (size_t i = 0; i < problem.observations.size(); ++i) {
    const BAObservation& o = problem.observations[i];
    const Camera& c = problem.cameras[o.camera];
    const Eigen::Vector3d& X = problem.points[o.point];
    if (!(c.WorldToCam(X).z() > 0)) {
      out[i] = std::numeric_limits<double>::quiet_NaN();
      continue;
    }
    out[i] = (c.Project(X) - o.kp2d_px).norm();
  }
  return out;
}

// Levenberg-Marquardt on the robust cost, the points eliminated (Schur
// complement, Triggs et al. 2000): each step linearises every observation
// with its Huber weight (IRLS: the model's gradient is the robust cost's),
// damps the normal equations by mu * diag (Marquardt; Ceres' default LM
// step control: mu from 1e-4, divided by max(1/3, 1 - (2 rho - 1)^3) on a
// successful step, multiplied by 2, 4, 8... on failed ones), and solves the
// reduced camera system densely. The points are split into one contiguous
// chunk per thread; each chunk accumulates its own reduced system, and the
// chunks are summed in order (no locks; the same thread count gives the same
// result). Camera 0 is fixed; the gauge camera's translation moves on its
// sphere (a 2-dimensional tangent step, then renormalised).
BundleAdjustmentSummary BundleAdjust(const BundleAdjustmentOptions& options, BAProblem* problem) {
  options.Check();
  using Clock = std::chrono::steady_clock;
  const auto t0 = Clock::now();
  auto since = [](Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); };
  const int C = static_cast<int>(problem->cameras.size());
  TRIPOSE_CHECK(C >= 2, "BundleAdjust: need at least 2 cameras, got " << C);
  for (const BAObservation& o : problem->observations) {
    TRIPOSE_CHECK(o.camera >= 0 && o.camera < C, "BundleAdjust: observation of camera " << o.camera);
    TRIPOSE_CHECK(o.point >= 0 && o.point < static_cast<int64_t>(problem->points.size()),
                  "BundleAdjust: observation of point " << o.point);
  }
  TRIPOSE_CHECK(problem->focal_group.empty() || static_cast<int>(problem->focal_group.size()) == C,
                "BundleAdjust: focal_group has " << problem->focal_group.size() << " entries for " << C << " cameras");
  std::vector<int> group(C);
  for (int c = 0; c < C; ++c) {
    group[c] = problem->focal_group.empty() ? c : problem->focal_group[c];
    TRIPOSE_CHECK(group[c] >= 0 && group[c] < C, "BundleAdjust: focal_group of camera " << c << " is " << group[c]);
  }
  BundleAdjustmentSummary summary;
  summary.num_residuals = static_cast<int64_t>(problem->observations.size());
  summary.num_points = static_cast<int64_t>(problem->points.size());
  if (problem->observations.empty()) {
    summary.termination = "no observations";
    return summary;
  }

  double loss_px = options.loss_px;
  if (loss_px <= 0) {
    std::vector<double> comps;
    comps.reserve(2 * problem->observations.size());
    for (const BAObservation& o : problem->observations) {
      const Camera& c = problem->cameras[o.camera];
      const Eigen::Vector3d& X = problem->points[o.point];
      if (!(c.WorldToCam(X).z() > 0)) continue;
      const Eigen::Vector2d d = c.Project(X) - o.kp2d_px;
      comps.push_back(std::abs(d.x()));
      comps.push_back(std::abs(d.y()));
    }
    loss_px = std::max(1.0, 2.5 * (comps.empty() ? 0.0 : RobustSigmaOfAbs(std::move(comps))));
  }
  summary.loss_px = loss_px;
  const double hub = loss_px, hub2 = loss_px * loss_px;

  // The observations used (positive weight), grouped by point (CSR).
  const int64_t P = static_cast<int64_t>(problem->points.size());
  std::vector<int64_t> point_start(static_cast<size_t>(P) + 1, 0);
  for (const BAObservation& o : problem->observations)
    if (o.weight > 0) ++point_start[o.point + 1];
  for (int64_t i = 0; i < P; ++i) point_start[i + 1] += point_start[i];
  const int64_t M = point_start[P];
  std::vector<int64_t> obs_of(static_cast<size_t>(M));
  {
    std::vector<int64_t> fill(point_start.begin(), point_start.end() - 1);
    for (size_t k = 0; k < problem->observations.size(); ++k) {
      const BAObservation& o = problem->observations[k];
      if (o.weight > 0) obs_of[fill[o.point]++] = static_cast<int64_t>(k);
    }
  }
  std::vector<char> camera_used(C, 0), group_used(C, 0);
  int64_t points_used = 0;
  for (int64_t i = 0; i < P; ++i) points_used += point_start[i + 1] > point_start[i];
  for (int64_t k : obs_of) camera_used[problem->observations[k].camera] = 1;
  for (int c = 0; c < C; ++c)
    if (camera_used[c]) group_used[group[c]] = 1;

  // Free camera parameters: a pose block per used camera but camera 0 (6,
  // or 5 for the gauge camera), then one focal scale per used group.
  std::vector<int> pose_at(C, -1), pose_dim(C, 0), focal_at(C, -1);
  int D = 0;
  for (int c = 1; c < C; ++c)
    if (camera_used[c]) {
      pose_at[c] = D;
      pose_dim[c] = c == problem->gauge_camera ? 5 : 6;
      D += pose_dim[c];
    }
  if (options.refine_focal)
    for (int g = 0; g < C; ++g)
      if (group_used[g]) focal_at[g] = D++;

  // State.
  std::vector<Eigen::Matrix3d> R(C);
  std::vector<Eigen::Vector3d> t(C);
  std::vector<double> focal(C, 1.0);
  std::vector<ProjectionModel> models;
  for (int c = 0; c < C; ++c) {
    R[c] = problem->cameras[c].cam_from_world_R;
    t[c] = problem->cameras[c].cam_from_world_t;
    models.emplace_back(problem->cameras[c]);
  }
  std::vector<Eigen::Vector3d> X = problem->points;
  const double gauge_radius =
      problem->gauge_camera >= 0 && problem->gauge_camera < C ? t[problem->gauge_camera].norm() : 0.0;

  // Tangent basis of the gauge camera's sphere at its current translation.
  auto sphere_basis = [](const Eigen::Vector3d& v) {
    const Eigen::Vector3d n = v.normalized();
    const Eigen::Vector3d a = std::abs(n.x()) < 0.9 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY();
    Eigen::Matrix<double, 3, 2> B;
    B.col(0) = (a - a.dot(n) * n).normalized();
    B.col(1) = n.cross(B.col(0));
    return B;
  };

  // Points in NC chunks (at least 256 points each, at most 16 chunks), each
  // with its own partial sums, taken by T threads as they come: the sums,
  // and so the result, do not depend on the thread count, and a slower
  // thread takes fewer chunks.
  const int NC = static_cast<int>(std::max<int64_t>(1, std::min<int64_t>(16, P / 256)));
  const int T = std::max(1, std::min(options.threads, NC));
  auto chunk_begin = [&](int k) { return P * k / NC; };

  // 0.5 sum rho of the residuals at (R, t, focal, X); non-finite: +inf.
  auto cost_at = [&](const std::vector<Eigen::Matrix3d>& Rc, const std::vector<Eigen::Vector3d>& tc,
                     const std::vector<double>& fc, const std::vector<Eigen::Vector3d>& Xc) {
    std::vector<double> part(NC, 0.0);
    ParallelFor(NC, T, [&](int64_t k) {
      double acc = 0.0;
      for (int64_t i = chunk_begin(static_cast<int>(k)); i < chunk_begin(static_cast<int>(k) + 1); ++i)
        for (int64_t q = point_start[i]; q < point_start[i + 1]; ++q) {
          const BAObservation& o = problem->observations[obs_of[q]];
          Eigen::Vector2d uv;
          models[o.camera].Project(Rc[o.camera] * Xc[i] + tc[o.camera], fc[group[o.camera]], &uv, nullptr, nullptr);
          const Eigen::Vector2d r = std::sqrt(o.weight) * (uv - o.kp2d_px);
          acc += HuberRho(r.squaredNorm(), hub2, hub);
        }
      part[k] = acc;
    });
    double total = 0.0;
    for (double v : part) total += v;
    return std::isfinite(total) ? 0.5 * total : std::numeric_limits<double>::infinity();
  };

  // Linearisation (per observation) at the current state.
  std::vector<LinearObs> lin(static_cast<size_t>(M));
  std::vector<Eigen::Matrix<double, 3, 2>> gauge_B(C);
  auto linearise = [&]() {
    for (int c = 0; c < C; ++c)
      if (pose_dim[c] == 5) gauge_B[c] = sphere_basis(t[c]);
    ParallelFor(NC, T, [&](int64_t k) {
      for (int64_t i = chunk_begin(static_cast<int>(k)); i < chunk_begin(static_cast<int>(k) + 1); ++i)
        for (int64_t q = point_start[i]; q < point_start[i + 1]; ++q) {
          const BAObservation& o = problem->observations[obs_of[q]];
          const int c = o.camera;
          const Eigen::Vector3d RX = R[c] * X[i];
          Eigen::Vector2d uv, d_s;
          Eigen::Matrix<double, 2, 3> d_p;
          models[c].Project(RX + t[c], focal[group[c]], &uv, &d_p, &d_s);
          const double sw = std::sqrt(o.weight);
          Eigen::Vector2d r = sw * (uv - o.kp2d_px);
          const double irls = std::sqrt(HuberWeight(r.squaredNorm(), hub2, hub));
          const double sc = sw * irls;
          LinearObs& L = lin[q];
          L.r = irls * r;
          L.jp = sc * d_p * R[c];
          L.n = 0;
          if (pose_at[c] >= 0) {
            // Left perturbation R <- Exp(w) R: d p / d w = -[R X]x.
            L.jc.block<2, 3>(0, 0) = -sc * d_p * Hat(RX);
            for (int m = 0; m < 3; ++m) L.idx[m] = pose_at[c] + m;
            if (pose_dim[c] == 6) {
              L.jc.block<2, 3>(0, 3) = sc * d_p;
              for (int m = 0; m < 3; ++m) L.idx[3 + m] = pose_at[c] + 3 + m;
            } else {
              L.jc.block<2, 2>(0, 3) = sc * d_p * gauge_B[c];
              for (int m = 0; m < 2; ++m) L.idx[3 + m] = pose_at[c] + 3 + m;
            }
            L.n = pose_dim[c];
          }
          if (focal_at[group[c]] >= 0) {
            L.jc.col(L.n) = sc * d_s;
            L.idx[L.n] = focal_at[group[c]];
            ++L.n;
          }
        }
    });
  };

  // The damped reduced camera system for mu (mu = 0: undamped), and the
  // points' blocks kept for the back substitution.
  std::vector<Eigen::Matrix3d> Uinv(static_cast<size_t>(P));
  std::vector<Eigen::Vector3d> gp(static_cast<size_t>(P));
  Eigen::VectorXd gc(D), diag_c(D);
  Eigen::MatrixXd S(D, D);
  std::vector<Eigen::Vector3d> diag_p(static_cast<size_t>(P));
  constexpr double kMinDiag = 1e-6, kMaxDiag = 1e32;  // Ceres' LM diagonal clamps
  // The camera blocks' Hessian diagonal does not depend on mu: computed once per linearisation.
  auto camera_diagonal = [&]() {
    std::vector<Eigen::VectorXd> part(NC, Eigen::VectorXd::Zero(D)), gpart(NC, Eigen::VectorXd::Zero(D));
    ParallelFor(NC, T, [&](int64_t k) {
      for (int64_t i = chunk_begin(static_cast<int>(k)); i < chunk_begin(static_cast<int>(k) + 1); ++i)
        for (int64_t q = point_start[i]; q < point_start[i + 1]; ++q) {
          const LinearObs& L = lin[q];
          for (int a = 0; a < L.n; ++a) {
            part[k](L.idx[a]) += L.jc.col(a).squaredNorm();
            gpart[k](L.idx[a]) += L.jc.col(a).dot(L.r);
          }
        }
    });
    diag_c.setZero();
    gc.setZero();
    for (int k = 0; k < NC; ++k) {
      diag_c += part[k];
      gc += gpart[k];
    }
  };
  // Per point, the camera parameters its observations touch, ascending
  // (the rows of its W block), and per observation where each of its
  // Jacobian columns goes among them; fixed for the whole solve.
  constexpr int kMaxLocal = 64;
  std::vector<int> local_start(static_cast<size_t>(P) + 1, 0), local_idx;
  std::vector<std::array<int8_t, kMaxCamParams>> col_local(static_cast<size_t>(M));
  linearise();  // the index lists; also the first iteration's linearisation
  for (int64_t i = 0; i < P; ++i) {
    std::vector<int> ids;
    for (int64_t q = point_start[i]; q < point_start[i + 1]; ++q)
      for (int a = 0; a < lin[q].n; ++a) ids.push_back(lin[q].idx[a]);
    std::sort(ids.begin(), ids.end());
    ids.erase(std::unique(ids.begin(), ids.end()), ids.end());
    TRIPOSE_CHECK(static_cast<int>(ids.size()) <= kMaxLocal,
                  "BundleAdjust: point " << i << " touches " << ids.size() << " camera parameters (at most "
                                         << kMaxLocal << ")");
    for (int64_t q = point_start[i]; q < point_start[i + 1]; ++q)
      for (int a = 0; a < lin[q].n; ++a)
        col_local[q][a] =
            static_cast<int8_t>(std::lower_bound(ids.begin(), ids.end(), lin[q].idx[a]) - ids.begin());
    local_idx.insert(local_idx.end(), ids.begin(), ids.end());
    local_start[i + 1] = static_cast<int>(local_idx.size());
  }
  // S and b: the upper triangle is accumulated (every index pair below is
  // ascending), then mirrored.
  auto build_reduced = [&](double mu, Eigen::VectorXd* b) {
    std::vector<Eigen::MatrixXd> Spart(NC, Eigen::MatrixXd::Zero(D, D));
    std::vector<Eigen::VectorXd> bpart(NC, Eigen::VectorXd::Zero(D));
    ParallelFor(NC, T, [&](int64_t k) {
      Eigen::MatrixXd& Sk = Spart[k];
      Eigen::VectorXd& bk = bpart[k];
      double W[kMaxLocal][3], WU[kMaxLocal][3];
      for (int64_t i = chunk_begin(static_cast<int>(k)); i < chunk_begin(static_cast<int>(k) + 1); ++i) {
        if (point_start[i + 1] == point_start[i]) continue;
        const int m = local_start[i + 1] - local_start[i];
        const int* ids = local_idx.data() + local_start[i];
        Eigen::Matrix3d U = Eigen::Matrix3d::Zero();
        Eigen::Vector3d g = Eigen::Vector3d::Zero();
        for (int a = 0; a < m; ++a) W[a][0] = W[a][1] = W[a][2] = 0.0;
        for (int64_t q = point_start[i]; q < point_start[i + 1]; ++q) {
          const LinearObs& L = lin[q];
          U.noalias() += L.jp.transpose() * L.jp;
          g.noalias() += L.jp.transpose() * L.r;
          for (int a = 0; a < L.n; ++a) {
            // V: this observation's camera-camera block (idx ascending).
            for (int c2 = a; c2 < L.n; ++c2) Sk(L.idx[a], L.idx[c2]) += L.jc.col(a).dot(L.jc.col(c2));
            // W: camera parameter x point.
            const Eigen::RowVector3d w = L.jc.col(a).transpose() * L.jp;
            double* row = W[col_local[q][a]];
            row[0] += w(0);
            row[1] += w(1);
            row[2] += w(2);
          }
        }
        const Eigen::Vector3d dp = U.diagonal().cwiseMax(kMinDiag).cwiseMin(kMaxDiag);
        diag_p[i] = dp;
        U.diagonal() += mu * dp;
        const Eigen::Matrix3d Ui = U.inverse();
        Uinv[i] = Ui;
        gp[i] = g;
        for (int a = 0; a < m; ++a)
          for (int e = 0; e < 3; ++e) WU[a][e] = W[a][0] * Ui(0, e) + W[a][1] * Ui(1, e) + W[a][2] * Ui(2, e);
        for (int a = 0; a < m; ++a) {
          const double* wu = WU[a];
          bk(ids[a]) -= wu[0] * g(0) + wu[1] * g(1) + wu[2] * g(2);
          for (int c2 = a; c2 < m; ++c2) Sk(ids[a], ids[c2]) -= wu[0] * W[c2][0] + wu[1] * W[c2][1] + wu[2] * W[c2][2];
        }
      }
    });
    S.setZero();
    *b = gc;
    for (int k = 0; k < NC; ++k) {
      S += Spart[k];
      *b += bpart[k];
    }
    for (int a = 0; a < D; ++a)
      for (int c2 = a + 1; c2 < D; ++c2) S(c2, a) = S(a, c2);
    for (int a = 0; a < D; ++a) S(a, a) += mu * std::min(kMaxDiag, std::max(kMinDiag, diag_c(a)));
  };

  double cost = cost_at(R, t, focal, X);
  summary.initial_cost = cost;
  if (!std::isfinite(cost)) {
    summary.termination = "FAILURE";
    summary.seconds = since(t0);
    return summary;
  }
  const double mu_initial = 1e-4;
  double mu = mu_initial, nu = 2.0;
  int settled_in_a_row = 0;
  std::string termination = "NO_CONVERGENCE";
  int iterations = 0;
  camera_diagonal();
  bool need_linearise = false;  // linearised above, at the start
  Eigen::VectorXd b(D), dc(D);
  std::vector<Eigen::Matrix3d> R_new = R;
  std::vector<Eigen::Vector3d> t_new = t, X_new = X;
  std::vector<double> focal_new = focal;
  std::vector<Eigen::Vector3d> dX(static_cast<size_t>(P), Eigen::Vector3d::Zero());
  for (; iterations < options.max_iterations; ) {
    if (since(t0) > options.max_seconds) break;
    auto tj = Clock::now();
    if (need_linearise) {
      linearise();
      camera_diagonal();
      need_linearise = false;
    }
    build_reduced(mu, &b);
    summary.jacobian_seconds += since(tj);
    auto ts = Clock::now();
    // S dc = -b (S symmetric positive definite when damped).
    dc.setZero();
    if (D > 0) {
      Eigen::LDLT<Eigen::MatrixXd> ldlt(S);
      dc = ldlt.solve(-b);
    }
    // Back substitution: dX_i = -U_i^-1 (g_i + W_i^T dc).
    ParallelFor(NC, T, [&](int64_t k) {
      for (int64_t i = chunk_begin(static_cast<int>(k)); i < chunk_begin(static_cast<int>(k) + 1); ++i) {
        if (point_start[i + 1] == point_start[i]) continue;
        Eigen::Vector3d rhs = gp[i];
        for (int64_t q = point_start[i]; q < point_start[i + 1]; ++q) {
          const LinearObs& L = lin[q];
          Eigen::Vector2d jd = Eigen::Vector2d::Zero();
          for (int a = 0; a < L.n; ++a) jd += L.jc.col(a) * dc(L.idx[a]);
          rhs.noalias() += L.jp.transpose() * jd;
        }
        dX[i] = -Uinv[i] * rhs;
      }
    });
    summary.linear_solver_seconds += since(ts);
    ++iterations;
    // The model's reduction 0.5 (-g.d + mu d^T D d) and the step's size.
    double gd = gc.dot(dc), dDd = 0.0, step2 = dc.squaredNorm(), x2 = 0.0;
    for (int a = 0; a < D; ++a) dDd += std::min(kMaxDiag, std::max(kMinDiag, diag_c(a))) * dc(a) * dc(a);
    {
      // The points' terms, and their candidate positions, by chunk.
      std::vector<std::array<double, 4>> part(NC, {0.0, 0.0, 0.0, 0.0});
      ParallelFor(NC, T, [&](int64_t k) {
        std::array<double, 4>& a = part[k];
        for (int64_t i = chunk_begin(static_cast<int>(k)); i < chunk_begin(static_cast<int>(k) + 1); ++i) {
          X_new[i] = X[i] + dX[i];
          if (point_start[i + 1] == point_start[i]) continue;
          a[0] += gp[i].dot(dX[i]);
          a[1] += (diag_p[i].array() * dX[i].array().square()).sum();
          a[2] += dX[i].squaredNorm();
          a[3] += X[i].squaredNorm();
        }
      });
      for (const auto& a : part) {
        gd += a[0];
        dDd += a[1];
        step2 += a[2];
        x2 += a[3];
      }
    }
    const double model_reduction = 0.5 * (-gd + mu * dDd);
    if (!dc.allFinite() || !std::isfinite(model_reduction)) {
      mu *= nu;
      nu *= 2;
      if (mu > 1e32) {
        termination = "CONVERGENCE";
        break;
      }
      continue;
    }
    // Candidate state.
    double moved = 0.0;
    for (int c = 0; c < C; ++c) {
      R_new[c] = R[c];
      t_new[c] = t[c];
      x2 += t[c].squaredNorm();
      if (pose_at[c] < 0) continue;
      const Eigen::Vector3d w = dc.segment<3>(pose_at[c]);
      R_new[c] = AngleAxisToRotation(w) * R[c];
      if (pose_dim[c] == 6) {
        t_new[c] = t[c] + dc.segment<3>(pose_at[c] + 3);
      } else {
        const Eigen::Vector3d moved_t = t[c] + gauge_B[c] * dc.segment<2>(pose_at[c] + 3);
        t_new[c] = gauge_radius * moved_t.normalized();
      }
      const double dist = std::max(1e-3, t[c].norm());
      moved = std::max(moved, w.cwiseAbs().maxCoeff());
      moved = std::max(moved, (t_new[c] - t[c]).cwiseAbs().maxCoeff() / dist);
    }
    for (int g = 0; g < C; ++g) {
      focal_new[g] = focal[g];
      if (focal_at[g] < 0) continue;
      focal_new[g] = std::min(options.focal_scale_max, std::max(options.focal_scale_min, focal[g] + dc(focal_at[g])));
      moved = std::max(moved, std::abs(focal_new[g] - focal[g]));
    }
    const double new_cost = cost_at(R_new, t_new, focal_new, X_new);
    const double rho = model_reduction > 0 ? (cost - new_cost) / model_reduction : -1.0;
    if (std::isfinite(new_cost) && new_cost < cost && rho > 0) {
      const double decrease = cost - new_cost;
      const bool undamped = mu <= mu_initial;
      R.swap(R_new);
      t.swap(t_new);
      X.swap(X_new);
      focal.swap(focal_new);
      cost = new_cost;
      need_linearise = true;
      mu *= std::max(1.0 / 3.0, 1.0 - std::pow(2.0 * rho - 1.0, 3));
      mu = std::max(mu, 1e-16);
      nu = 2.0;
      if (decrease <= options.function_tolerance * (cost + decrease)) {
        termination = "CONVERGENCE";
        break;
      }
      if (std::sqrt(step2) <= 1e-8 * (std::sqrt(x2) + 1e-8)) {
        termination = "CONVERGENCE";
        break;
      }
      // The cameras settled: two successful undamped steps in a row that
      // moved no camera parameter by more than the tolerance.
      if (options.camera_tolerance > 0) {
        settled_in_a_row = moved <= options.camera_tolerance && undamped ? settled_in_a_row + 1 : 0;
        if (settled_in_a_row >= 2) {
          summary.stopped_by_camera_tolerance = true;
          termination = "USER_SUCCESS";
          break;
        }
      }
    } else {
      mu *= nu;
      nu *= 2;
      settled_in_a_row = 0;
      if (mu > 1e32) {
        termination = "CONVERGENCE";
        break;
      }
    }
  }
  summary.success = true;
  summary.iterations = iterations;
  summary.final_cost = cost;
  summary.termination = termination;
  for (int c = 0; c < C; ++c) {
    Camera& cam = problem->cameras[c];
    cam.cam_from_world_R = R[c];
    cam.cam_from_world_t = t[c];
    if (options.refine_focal) {
      cam.K(0, 0) *= focal[group[c]];
      cam.K(1, 1) *= focal[group[c]];
      cam.K(0, 1) *= focal[group[c]];
    }
  }
  for (int64_t i = 0; i < P; ++i)
    if (point_start[i + 1] > point_start[i]) problem->points[i] = X[i];

  if (options.compute_covariance) {
    // The cameras' covariance: the inverse of the undamped reduced camera
    // system at the solution (the points marginalised), scaled by the
    // residual variance 2 cost / (residuals - parameters).
    const auto tc = Clock::now();
    const double nan = std::numeric_limits<double>::quiet_NaN();
    summary.rotation_sigma_deg.assign(C, nan);
    summary.focal_sigma_rel.assign(C, nan);
    linearise();
    camera_diagonal();
    build_reduced(0.0, &b);
    const double dof = 2.0 * static_cast<double>(M) - D - 3.0 * static_cast<double>(points_used);
    const double var = dof > 0 ? 2.0 * cost / dof : nan;
    Eigen::MatrixXd cov;
    bool ok = D > 0 && std::isfinite(var) && S.allFinite();
    if (ok) {
      Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(S);
      const Eigen::VectorXd& ev = eig.eigenvalues();
      ok = eig.info() == Eigen::Success && ev(0) > 1e-12 * std::max(1e-300, ev(D - 1));
      if (ok) cov = eig.eigenvectors() * ev.cwiseInverse().asDiagonal() * eig.eigenvectors().transpose();
    }
    for (int c = 0; c < C; ++c) {
      if (c == 0) summary.rotation_sigma_deg[c] = 0.0;
      if (!options.refine_focal) summary.focal_sigma_rel[c] = 0.0;
      if (!ok) continue;
      if (pose_at[c] >= 0) {
        const double tr = cov.block<3, 3>(pose_at[c], pose_at[c]).trace();
        summary.rotation_sigma_deg[c] = std::sqrt(var * tr) * 180.0 / M_PI;
      }
      if (options.refine_focal && focal_at[group[c]] >= 0) {
        const int a = focal_at[group[c]];
        summary.focal_sigma_rel[c] = std::sqrt(var * cov(a, a)) / focal[group[c]];
      }
    }
    summary.covariance_seconds = since(tc);
  }
  summary.seconds = since(t0);
  return summary;
}

}  // namespace tripose
