#include "tripose/calib/bundle_adjustment.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <limits>
#include <memory>
#include <sstream>

#include <ceres/ceres.h>
#include <ceres/product_manifold.h>
#include <ceres/rotation.h>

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
// scaled by `s`.
struct ProjectionModel {
  double fx, fy, skew, cx, cy;
  double k1, k2, p1, p2, k3;
  explicit ProjectionModel(const Camera& c)
      : fx(c.K(0, 0)), fy(c.K(1, 1)), skew(c.K(0, 1)), cx(c.K(0, 2)), cy(c.K(1, 2)), k1(c.dist[0]), k2(c.dist[1]),
        p1(c.dist[2]), p2(c.dist[3]), k3(c.dist[4]) {}

  // pose: angle-axis (3) then translation (3), cam_from_world.
  template <typename T>
  void Project(const T* pose, const T& s, const T* X, T* uv) const {
    const T* t = pose + 3;
    T p[3];
    ceres::AngleAxisRotatePoint(pose, X, p);
    p[0] += t[0];
    p[1] += t[1];
    p[2] += t[2];
    // Behind or at the camera: keep the residual finite (it is large anyway).
    const T z = p[2] > T(1e-6) ? p[2] : T(1e-6);
    const T x = p[0] / z, y = p[1] / z;
    const T r2 = x * x + y * y;
    const T radial = T(1) + r2 * (T(k1) + r2 * (T(k2) + r2 * T(k3)));
    const T xd = x * radial + T(2 * p1) * x * y + T(p2) * (r2 + T(2) * x * x);
    const T yd = y * radial + T(p1) * (r2 + T(2) * y * y) + T(2 * p2) * x * y;
    uv[0] = s * (T(fx) * xd + T(skew) * yd) + T(cx);
    uv[1] = s * T(fy) * yd + T(cy);
  }
};

struct ReprojectionCost {
  ReprojectionCost(const ProjectionModel& model, const Eigen::Vector2d& obs, double sqrt_w)
      : model_(model), u_(obs.x()), v_(obs.y()), sqrt_w_(sqrt_w) {}

  template <typename T>
  bool operator()(const T* pose, const T* focal_scale, const T* X, T* r) const {
    T uv[2];
    model_.Project(pose, focal_scale[0], X, uv);
    r[0] = T(sqrt_w_) * (uv[0] - T(u_));
    r[1] = T(sqrt_w_) * (uv[1] - T(v_));
    return true;
  }

  ProjectionModel model_;
  double u_, v_, sqrt_w_;
};

// Stops the solve once two successful, undamped iterations in a row moved no
// camera parameter by more than the tolerance (BundleAdjustmentOptions::camera_tolerance).
class CameraConvergence : public ceres::IterationCallback {
 public:
  CameraConvergence(const std::vector<std::array<double, 6>>* pose, const std::vector<double>* focal,
                    double tolerance, double min_radius)
      : pose_(pose), focal_(focal), tol_(tolerance), min_radius_(min_radius), prev_pose_(*pose),
        prev_focal_(*focal) {}
  ceres::CallbackReturnType operator()(const ceres::IterationSummary& s) override {
    if (s.iteration == 0 || !s.step_is_successful) return ceres::SOLVER_CONTINUE;
    double moved = 0.0;
    for (size_t c = 0; c < pose_->size(); ++c) {
      const auto &p = (*pose_)[c], &pp = prev_pose_[c];
      const double dist = std::max(1e-3, std::sqrt(pp[3] * pp[3] + pp[4] * pp[4] + pp[5] * pp[5]));
      for (int k = 0; k < 3; ++k) {
        moved = std::max(moved, std::abs(p[k] - pp[k]));
        moved = std::max(moved, std::abs(p[3 + k] - pp[3 + k]) / dist);
      }
      moved = std::max(moved, std::abs((*focal_)[c] - prev_focal_[c]));
    }
    prev_pose_ = *pose_;
    prev_focal_ = *focal_;
    // A small step only counts while Levenberg-Marquardt is undamped (its
    // trust region at least the initial one): after rejected steps shrink
    // the region, a tiny step says nothing about convergence. Two in a row.
    const bool settled = moved <= tol_ && s.trust_region_radius >= min_radius_;
    settled_in_a_row_ = settled ? settled_in_a_row_ + 1 : 0;
    if (settled_in_a_row_ < 2) return ceres::SOLVER_CONTINUE;
    stopped_ = true;
    return ceres::SOLVER_TERMINATE_SUCCESSFULLY;
  }
  bool stopped() const { return stopped_; }

 private:
  const std::vector<std::array<double, 6>>* pose_;
  const std::vector<double>* focal_;
  double tol_, min_radius_;
  int settled_in_a_row_ = 0;
  std::vector<std::array<double, 6>> prev_pose_;
  std::vector<double> prev_focal_;
  bool stopped_ = false;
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

BundleAdjustmentSummary BundleAdjust(const BundleAdjustmentOptions& options, BAProblem* problem) {
  options.Check();
  const auto t0 = std::chrono::steady_clock::now();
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

  // One parameter block per camera pose (angle-axis, translation): the
  // reduced camera system of the Schur solver then has one block per camera,
  // not two, which quarters the cells that the elimination of every point
  // updates (under a lock per cell when threaded).
  std::vector<std::array<double, 6>> pose(C);
  std::vector<double> focal(C, 1.0);
  std::vector<ProjectionModel> models;
  for (int c = 0; c < C; ++c) {
    const Eigen::Vector3d aa = RotationToAngleAxis(problem->cameras[c].cam_from_world_R);
    for (int i = 0; i < 3; ++i) {
      pose[c][i] = aa[i];
      pose[c][3 + i] = problem->cameras[c].cam_from_world_t[i];
    }
    models.emplace_back(problem->cameras[c]);
  }
  std::vector<std::array<double, 3>> pts(problem->points.size());
  for (size_t i = 0; i < pts.size(); ++i)
    for (int k = 0; k < 3; ++k) pts[i][k] = problem->points[i][k];

  ceres::HuberLoss loss(loss_px);
  ceres::Problem::Options po;
  po.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  po.enable_fast_removal = false;
  ceres::Problem pb(po);
  std::vector<char> point_used(pts.size(), 0);
  for (const BAObservation& o : problem->observations) {
    if (!(o.weight > 0)) continue;
    auto* cost = new ceres::AutoDiffCostFunction<ReprojectionCost, 2, 6, 1, 3>(
        new ReprojectionCost(models[o.camera], o.kp2d_px, std::sqrt(o.weight)));
    pb.AddResidualBlock(cost, &loss, pose[o.camera].data(), &focal[group[o.camera]], pts[o.point].data());
    point_used[o.point] = 1;
  }
  for (int c = 0; c < C; ++c) {
    if (!pb.HasParameterBlock(pose[c].data())) continue;
    if (c == 0) {
      pb.SetParameterBlockConstant(pose[c].data());
    } else if (c == problem->gauge_camera) {
      pb.SetManifold(pose[c].data(),
                     new ceres::ProductManifold<ceres::EuclideanManifold<3>, ceres::SphereManifold<3>>());
    }
  }
  for (int c = 0; c < C; ++c) {
    if (!pb.HasParameterBlock(&focal[c])) continue;
    if (options.refine_focal) {
      pb.SetParameterLowerBound(&focal[c], 0, options.focal_scale_min);
      pb.SetParameterUpperBound(&focal[c], 0, options.focal_scale_max);
    } else {
      pb.SetParameterBlockConstant(&focal[c]);
    }
  }

  ceres::Solver::Options so;
  so.linear_solver_type = ceres::DENSE_SCHUR;
  auto ordering = std::make_shared<ceres::ParameterBlockOrdering>();
  for (size_t i = 0; i < pts.size(); ++i)
    if (point_used[i]) ordering->AddElementToGroup(pts[i].data(), 0);
  for (int c = 0; c < C; ++c) {
    if (!pb.HasParameterBlock(pose[c].data())) continue;
    ordering->AddElementToGroup(pose[c].data(), 1);
  }
  for (int c = 0; c < C; ++c)
    if (pb.HasParameterBlock(&focal[c])) ordering->AddElementToGroup(&focal[c], 1);
  so.linear_solver_ordering = ordering;
  so.max_num_iterations = options.max_iterations;
  so.function_tolerance = options.function_tolerance;
  so.max_solver_time_in_seconds = options.max_seconds;
  so.num_threads = options.threads;
  so.logging_type = ceres::SILENT;
  std::unique_ptr<CameraConvergence> camera_stop;
  if (options.camera_tolerance > 0) {
    camera_stop = std::make_unique<CameraConvergence>(&pose, &focal, options.camera_tolerance,
                                                      so.initial_trust_region_radius);
    so.update_state_every_iteration = true;
    so.callbacks.push_back(camera_stop.get());
  }
  ceres::Solver::Summary cs;
  ceres::Solve(so, &pb, &cs);
  summary.stopped_by_camera_tolerance = camera_stop && camera_stop->stopped();

  summary.success = cs.IsSolutionUsable();
  summary.iterations = static_cast<int>(cs.iterations.size()) - 1;
  summary.initial_cost = cs.initial_cost;
  summary.final_cost = cs.final_cost;
  summary.termination = ceres::TerminationTypeToString(cs.termination_type);
  summary.jacobian_seconds = cs.jacobian_evaluation_time_in_seconds;
  summary.linear_solver_seconds = cs.linear_solver_time_in_seconds;
  if (summary.success) {
    for (int c = 0; c < C; ++c) {
      Camera& cam = problem->cameras[c];
      cam.cam_from_world_R = AngleAxisToRotation(Eigen::Vector3d(pose[c][0], pose[c][1], pose[c][2]));
      cam.cam_from_world_t = Eigen::Vector3d(pose[c][3], pose[c][4], pose[c][5]);
      if (options.refine_focal) {
        cam.K(0, 0) *= focal[group[c]];
        cam.K(1, 1) *= focal[group[c]];
        cam.K(0, 1) *= focal[group[c]];
      }
    }
    for (size_t i = 0; i < pts.size(); ++i) problem->points[i] = Eigen::Vector3d(pts[i][0], pts[i][1], pts[i][2]);
    if (options.compute_covariance) {
      const auto tc = std::chrono::steady_clock::now();
      const double nan = std::numeric_limits<double>::quiet_NaN();
      summary.rotation_sigma_deg.assign(C, nan);
      summary.focal_sigma_rel.assign(C, nan);
      std::vector<std::pair<const double*, const double*>> blocks;
      for (int c = 0; c < C; ++c) {
        if (pb.HasParameterBlock(pose[c].data()) && !pb.IsParameterBlockConstant(pose[c].data()))
          blocks.emplace_back(pose[c].data(), pose[c].data());
        if (options.refine_focal && group[c] == c && pb.HasParameterBlock(&focal[c]))
          blocks.emplace_back(&focal[c], &focal[c]);
      }
      ceres::Covariance::Options co;
      co.num_threads = options.threads;
      ceres::Covariance cov(co);
      const double dof = static_cast<double>(cs.num_residuals_reduced) - cs.num_effective_parameters_reduced;
      const double var = dof > 0 ? 2.0 * cs.final_cost / dof : nan;
      if (!blocks.empty() && std::isfinite(var) && cov.Compute(blocks, &pb)) {
        for (int c = 0; c < C; ++c) {
          if (c == 0) summary.rotation_sigma_deg[c] = 0.0;
          if (pb.HasParameterBlock(pose[c].data()) && !pb.IsParameterBlockConstant(pose[c].data())) {
            double m[36];  // row-major 6x6, the angle-axis block first
            if (cov.GetCovarianceBlock(pose[c].data(), pose[c].data(), m))
              summary.rotation_sigma_deg[c] = std::sqrt(var * (m[0] + m[7] + m[14])) * 180.0 / M_PI;
          }
          if (!options.refine_focal) {
            summary.focal_sigma_rel[c] = 0.0;
          } else if (pb.HasParameterBlock(&focal[group[c]])) {
            double m = 0;
            if (cov.GetCovarianceBlock(&focal[group[c]], &focal[group[c]], &m))
              summary.focal_sigma_rel[c] = std::sqrt(var * m) / focal[group[c]];
          }
        }
      }
      summary.covariance_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - tc).count();
    }
  }
  summary.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return summary;
}

}  // namespace tripose
