// Bundle adjustment of a rig over many frames: Levenberg-Marquardt with the
// points eliminated (Schur complement), analytic Jacobians, the reduced
// camera system dense, the points split over threads (bundle_adjustment.cc).
//
// Unknowns: the pose of every camera but camera 0 (a rotation, stepped as
// R <- Exp(w) R, and a translation; cam_from_world), one 3D point per (frame, joint) track and, with
// refine_focal, one focal scale per camera (fx and fy scaled together,
// bounded to [focal_scale_min, focal_scale_max], default [0.7, 1.3]). Residual per observation, in pixels, with the
// camera's own distortion:
//   r = sqrt(w) * (project(K * s, dist, R X + t) - kp2d_px)
// where w is the detector confidence; the loss is Huber with scale loss_px.
// Gauges: camera 0 is fixed (world = camera 0) and the translation of
// `gauge_camera` stays on its sphere (|t| fixed), which removes the scale
// freedom; scale.h sets the metric scale afterwards.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "tripose/geometry/camera.h"

namespace tripose {

struct BundleAdjustmentOptions {
  double loss_px = 0.0;              // Huber scale, px; 0: 2.5 robust sigmas of the initial residuals (>= 1 px)
  bool refine_focal = false;         // also refine one focal scale per camera
  double focal_scale_min = 0.7;      // refine_focal: bounds of each camera's focal scale in one solve
  double focal_scale_max = 1.3;
  int max_iterations = 50;           // Levenberg-Marquardt iterations
  double function_tolerance = 1e-7;  // relative cost change to stop
  // Also stop once two successful undamped iterations in a row (trust region
  // at least its initial size) moved no camera parameter by more than this:
  // rotation (radians, angle-axis components), translation (relative to the
  // camera's distance |t|, at least 1 mm), focal scale.
  // Robust losses make the tail of Levenberg-Marquardt crawl (residuals in
  // Huber's linear part: the model overstates their curvature, steps shrink
  // geometrically) while the cameras no longer change. 0: off.
  double camera_tolerance = 1e-7;
  double max_seconds = 60.0;         // wall-clock cap of one solve
  int threads = 1;                   // threads (up to 16 fixed chunks of points: any count, the same result)
  // After the solve: the covariance of the camera parameters (the inverse
  // of the undamped reduced camera system at the solution, the points
  // marginalised), scaled by the residual variance
  // 2 cost / (residuals - parameters); 1 sigma in the summary.
  bool compute_covariance = false;
  void Check() const;
};

struct BAObservation {
  int camera = 0;
  int64_t point = 0;        // index into BAProblem::points
  Eigen::Vector2d kp2d_px;  // observed pixel (distorted, as detected)
  double weight = 1.0;      // confidence
};

struct BAProblem {
  std::vector<Camera> cameras;          // poses (and focals) in/out; camera 0 is held fixed
  std::vector<Eigen::Vector3d> points;  // in/out, world frame
  std::vector<BAObservation> observations;
  int gauge_camera = -1;  // |t| of this camera held fixed; -1: none
  // refine_focal: cameras with the same group share one focal scale
  // (same lens model); empty: one scale per camera.
  std::vector<int> focal_group;
};

struct BundleAdjustmentSummary {
  bool success = false;
  int iterations = 0;
  double initial_cost = 0, final_cost = 0;  // 0.5 sum of the robustified squares (as Ceres counts it)
  double loss_px = 0;                       // the Huber scale used
  double seconds = 0;
  // Linearisation and reduced system (Jacobians), solve and back substitution (linear solver).
  double jacobian_seconds = 0, linear_solver_seconds = 0;
  int64_t num_residuals = 0, num_points = 0;
  // CONVERGENCE (function or step tolerance), NO_CONVERGENCE (iteration or
  // time limit), USER_SUCCESS (camera_tolerance), FAILURE (a non-finite
  // initial cost), as Ceres names them.
  std::string termination;
  bool stopped_by_camera_tolerance = false;  // ended by camera_tolerance (termination USER_SUCCESS)
  // compute_covariance: per camera, 1 sigma of its rotation (degrees,
  // sqrt of the trace of the covariance of the rotation step w; 0 for camera 0, the
  // reference) and of its focal (fraction of the focal; 0 when fixed). NaN
  // per entry when the covariance could not be computed (rank deficient).
  std::vector<double> rotation_sigma_deg, focal_sigma_rel;
  double covariance_seconds = 0;
  std::string BriefReport() const;
};

BundleAdjustmentSummary BundleAdjust(const BundleAdjustmentOptions& options, BAProblem* problem);

// Pixel reprojection error of each observation (NaN when behind the camera).
std::vector<double> ReprojectionErrorsPx(const BAProblem& problem);

}  // namespace tripose
