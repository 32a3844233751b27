// Triangulation.
//
// Two-view optimal (Hartley & Sturm 1997, "Triangulation", CVIU 68(2)):
// move the correspondence to the closest pair (in pixel/normalised distance)
// that satisfies the epipolar constraint by minimising a degree-6 polynomial
// in the epipolar-line parameter, then triangulate linearly. Equivalent to
// cv::correctMatches + cv::triangulatePoints.
//
// Multi-view: confidence-weighted DLT (each view contributes w * [x P3 - P1;
// y P3 - P2]), then Gauss-Newton refinement of the weighted reprojection
// error, and optionally RANSAC over views to reject a wrong detection.
#pragma once

#include <vector>

#include <Eigen/Core>

namespace tripose {

// Moves (x1, x2) to the optimal epipolar-consistent pair for F
// (x2^T F x1 = 0). Coordinates are whatever F is expressed in.
void HartleySturmCorrect(const Eigen::Matrix3d& F, const Eigen::Vector2d& x1, const Eigen::Vector2d& x2,
                         Eigen::Vector2d* x1_corrected, Eigen::Vector2d* x2_corrected);

// Linear two-view triangulation (homogeneous DLT) from 3x4 projections.
Eigen::Vector3d TriangulateTwoViewLinear(const Eigen::Matrix<double, 3, 4>& P1, const Eigen::Matrix<double, 3, 4>& P2,
                                         const Eigen::Vector2d& x1, const Eigen::Vector2d& x2);

// Hartley-Sturm correction followed by linear triangulation. P1 = [I|0],
// P2 = [R|t], x in normalised coordinates.
Eigen::Vector3d TriangulateOptimal(const Eigen::Matrix3d& R, const Eigen::Vector3d& t, const Eigen::Vector2d& x1,
                                   const Eigen::Vector2d& x2);

struct ViewObservation {
  Eigen::Matrix<double, 3, 4> P;   // cam_from_world projection in normalised coordinates ([R|t])
  Eigen::Vector2d x;               // normalised (undistorted) coordinates
  double weight = 1.0;             // confidence
  double focal_px = 1.0;           // to report reprojection error in pixels
};

struct TriangulationOptions {
  bool refine = true;              // Gauss-Newton on the weighted reprojection error
  int refine_iterations = 5;
  bool ransac_over_views = true;   // reject a wrong detection when >= 3 views
  double view_outlier_px = 15.0;   // reprojection error that marks a view as an outlier, pixels
  int min_views = 2;
  void Check() const;
};

struct TriangulatedPoint {
  Eigen::Vector3d point_in_world = Eigen::Vector3d::Zero();
  bool valid = false;              // false: fewer than min_views, or behind the cameras
  double mean_reproj_px = 0.0;     // over the views used
  unsigned views_used_mask = 0;    // bit i: observation i used
};

TriangulatedPoint TriangulateMultiView(const std::vector<ViewObservation>& views, const TriangulationOptions& options);

// Weighted DLT only (no refinement, no view RANSAC): the fast path.
bool TriangulateDLT(const std::vector<ViewObservation>& views, Eigen::Vector3d* point_in_world);

}  // namespace tripose
