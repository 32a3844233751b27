// Pooled relative pose of one camera pair (the default method).
//
// A rig's cameras are static, so every frame and joint seen by both cameras
// is a correspondence of the same two-view geometry. Pooling thousands of
// them makes the pose far better conditioned than per-frame estimates from
// 17 points:
//   1. RANSAC over a random subset (max_ransac_points) with the normalised
//      8-point algorithm on normalised coordinates (samples of 16: minimal
//      samples are too noisy for a narrow field of view), each solution
//      projected to the essential manifold, Sampson distance with threshold
//      sampson_threshold_px / f (f: mean focal of the two cameras), LO refits;
//   2. the four (R, t) of E and the cheirality test on the inliers; the
//      noise sigma from the robust spread of the Sampson distances sets the
//      refinement's inliers (3 sigmas) and Cauchy scale;
//   3. nonlinear refinement (Levenberg-Marquardt, Cauchy loss) of (R, t) on the essential manifold
//      (R as angle-axis, t on the unit sphere) minimising the confidence-
//      weighted Sampson error with a Cauchy loss;
//   0. degeneracy test: when one homography (normalised DLT) maps the
//      correspondences with a median error below min_homography_error_px,
//      the points are (nearly) planar or collinear or the cameras share a
//      centre, and the pair is rejected with that message;
//   4. degeneracy checks on the triangulated inliers: a median parallax
//      below min_parallax_deg (pure rotation or far away), or points that
//      are nearly planar or collinear (smallest / largest principal spread
//      below min_spread_ratio), make the pair invalid with a message.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "tripose/calib/observations.h"
#include "tripose/calib/view_filter.h"
#include "tripose/geometry/epipolar.h"
#include "tripose/geometry/ransac.h"

namespace tripose {

struct PoolingOptions {
  double min_confidence = 0.3;   // observations with a lower confidence are not pooled (nor used in the BA)
  bool use_view_filter = false;  // pool only views that pass the paper's view filter
  ViewFilterOptions view_filter;
  void Check() const;
};

// The pooled correspondences of one pair (cam_a < cam_b), normalised coordinates.
struct PairCorrespondences {
  int cam_a = 0, cam_b = 0;
  std::vector<Eigen::Vector2d> xa, xb;
  std::vector<double> weight;     // min of the two confidences
  std::vector<int64_t> point_id;  // track id: (sequence offset + frame) * 17 + joint
};

// frames_by_sequence[s]: the frames of sequence s to pool (empty vector: all).
// The pairs are filled on up to `threads` threads, one pair per task; each
// pair's entries are in frame order whatever the thread count.
std::vector<PairCorrespondences> PoolCorrespondences(
    const std::vector<NormalizedSequence>& sequences, const PoolingOptions& options,
    const std::vector<std::vector<int64_t>>* frames_by_sequence = nullptr, int threads = 1);

// The correspondences of one pair (cam_a < cam_b), the same as that pair's
// entry of PoolCorrespondences: for a caller that pools, uses and frees
// one pair at a time (the calibration, on its threads).
PairCorrespondences PoolPairCorrespondences(const std::vector<NormalizedSequence>& sequences,
                                            const PoolingOptions& options,
                                            const std::vector<std::vector<int64_t>>* frames_by_sequence, int cam_a,
                                            int cam_b);

struct PairPoseOptions {
  double sampson_threshold_px = 10.0;  // RANSAC inlier threshold, px (divided by the mean focal); the
                                       // refinement's inliers are within min(this, 3 robust sigmas)
  int max_ransac_points = 4000;        // RANSAC hypotheses are scored on a random subset this large
  double ransac_confidence = 0.9999;
  int ransac_max_iterations = 5000;
  uint64_t seed = 7;
  bool refine = true;                    // nonlinear refinement of the Sampson error
  int refine_max_points = 20000;         // refinement uses at most this many inliers (evenly strided)
  double refine_loss_px = 0.0;           // Cauchy scale of the refinement, px; 0: the robust sigma (>= 0.5)
  int min_inliers = 30;                  // fewer inliers: the pair is not valid
  double min_parallax_deg = 1.0;         // median triangulation angle of the inliers, degrees
  double min_spread_ratio = 0.02;        // sqrt(smallest / largest eigenvalue) of the inlier cloud
  double min_homography_error_px = 4.0;  // a homography fitting all correspondences better: degenerate
  int threads = 1;                       // unused (the refinement is serial; pairs run in parallel)
  void Check() const;
};

struct PairPoseResult {
  int cam_a = 0, cam_b = 0;
  bool valid = false;
  std::string failure;  // why not valid (empty when valid)
  RelativePose pose;    // cam_b_from_cam_a, |t| = 1
  int64_t num_correspondences = 0;
  int64_t num_inliers = 0;         // on every correspondence, after refinement
  double noise_sigma_px = 0;       // robust sigma of the RANSAC model's Sampson distances
  double inlier_threshold_px = 0;  // the refinement's inlier threshold
  int ransac_iterations = 0;
  double median_sampson_px = 0;  // over the inliers
  double median_parallax_deg = 0;
  double spread_ratio = 0;          // sqrt(l3 / l1) of the triangulated inliers
  double homography_median_px = 0;  // median transfer error of the best homography (degeneracy test)
  double collinearity_ratio = 0;    // sqrt(l2 / l1)
  std::vector<char> inlier_mask;    // one per correspondence
  std::string BriefReport() const;
};

PairPoseResult EstimatePairPose(const PairCorrespondences& corr, double focal_px, const PairPoseOptions& options);

}  // namespace tripose
