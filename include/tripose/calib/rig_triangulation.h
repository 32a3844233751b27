// Triangulation of every frame with a calibrated rig (the default method).
// Per frame and joint: every camera whose observation has confidence >=
// min_confidence contributes; confidence-weighted DLT, Gauss-Newton
// refinement of the weighted reprojection error, and RANSAC over views when
// there are >= 3 (geometry/triangulation.h TriangulateMultiView). The joint
// is missing (NaN) with fewer than min_views views or when it lands behind a
// camera. Reprojection errors are in pixels (undistorted, focal-scaled).
#pragma once

#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "tripose/calib/observations.h"
#include "tripose/core/joint_array.h"
#include "tripose/core/json.h"
#include "tripose/geometry/camera.h"
#include "tripose/geometry/triangulation.h"

namespace tripose {

struct RigTriangulationOptions {
  // Refinement, view RANSAC, min views. triangulation.view_outlier_px is the
  // view-outlier threshold when auto_view_outlier is false, and the floor of
  // the automatic one otherwise.
  TriangulationOptions triangulation;
  double min_confidence = 0.05;  // observations below this confidence are not used
  int threads = 1;               // frames in up to 64 chunks on the threads (any count, the same result)
  // Automatic view-outlier threshold: view_outlier_sigmas x the keypoint
  // noise sigma that EstimateKeypointNoisePx measures on the sequence, and
  // at least triangulation.view_outlier_px. A fixed threshold below the noise
  // rejects good views (a 15 px threshold drops a third of the views at 10 px
  // noise); one far above it keeps wrong detections.
  bool auto_view_outlier = true;
  double view_outlier_sigmas = 4.0;
  // A joint missing for at most this many consecutive frames between two
  // triangulated ones is interpolated linearly (FillShortGaps; 0: none).
  int fill_gap_frames = 2;
  void Check() const;
};


// The noise of the keypoints, px per coordinate, measured with the rig: on a
// sample of joints (every frame of up to 2,000, each joint seen by >= 3
// views), the reprojection residual of every view at the triangulated point,
// scaled by sqrt(2N / (2N - 3)) for the degrees of freedom the point takes
// from the N views that made it; sigma = 1.4826 x the median absolute
// residual component. Two passes: the all-view weighted DLT gives a first
// sigma; then the robust point (view RANSAC at 3 of those sigmas), so that a
// wrong detection neither pulls the point nor, being a minority, moves the
// median. NaN when fewer than 20 residuals were measured. *residuals
// (optional): how many were.
// What a triangulation cannot vouch for, one sentence each: a camera whose
// share of rejected keypoints is above 10% and above 3 x the median share of
// the others (a wrong camera model, a time offset, another person), and
// fewer than half of the frames complete. `offered`/`used`: per camera,
// summed over sequences (RigTriangulationStats); names: the cameras.
std::vector<std::string> TriangulationWarnings(const std::vector<std::string>& names,
                                               const std::vector<int64_t>& offered, const std::vector<int64_t>& used,
                                               int64_t frames, int64_t frames_complete);

double EstimateKeypointNoisePx(const std::vector<Camera>& rig, const NormalizedSequence& sequence,
                               const RigTriangulationOptions& options, int64_t* residuals = nullptr);

struct RigTriangulationStats {
  int64_t frames = 0;
  int64_t frames_complete = 0;  // all 17 joints in the output (triangulated or interpolated)
  int64_t frames_complete_triangulated = 0;  // all 17 joints triangulated
  int64_t joints_interpolated = 0;           // short gaps filled (RigTriangulationOptions::fill_gap_frames)
  int64_t joints = 0, joints_triangulated = 0;
  double coverage = 0;                        // frames_complete / frames
  double joint_coverage = 0;                  // joints_triangulated / joints
  std::vector<int64_t> views_used_histogram;  // [k]: joints triangulated from k views
  int64_t views_rejected = 0;                 // observations offered but not used (view RANSAC)
  double reproj_median_px = 0, reproj_p90_px = 0, reproj_mean_px = 0;  // over triangulated joints
  double view_outlier_px = 0;                                          // the view-outlier threshold used
  double noise_sigma_px =
      std::numeric_limits<double>::quiet_NaN();  // measured (automatic threshold); NaN: not measured
  bool view_outlier_auto = false;
  // Per camera (default method): its keypoints at the joints that were
  // triangulated, and of those the ones the view RANSAC kept. A camera whose
  // share of rejected keypoints stands out is a warning (TriangulationWarnings).
  std::vector<int64_t> camera_offered, camera_used;
  std::string method;  // "default" or "paper"
  Json ToJson() const;
  std::string BriefReport() const;
};

struct RigTriangulation {
  JointArray pose3d_world;          // (F,17,3) metres, NaN where missing
  std::vector<float> quality_px;    // F*17, NaN where missing
  std::vector<uint8_t> views_used;  // F*17 number of views used
  RigTriangulationStats stats;
  // F frames with every joint missing (NaN, 0 views).
  static RigTriangulation Empty(int64_t frames);
};

// Interpolates, per joint, every run of at most max_gap_frames missing
// frames that has a triangulated frame on both sides, linearly in time. An
// interpolated joint keeps quality NaN and 0 views (it was not
// triangulated); stats.joints_interpolated counts them, and frames_complete
// and coverage count complete output poses (frames_complete_triangulated:
// before the filling). Returns the joints filled.
int64_t FillShortGaps(int max_gap_frames, RigTriangulation* tri);

// In memory, from pixels: `rig` (calibrated cameras, in the order of
// sequence.kp2d_px) and one (F,17,3) keypoint array per camera; the keypoints
// are undistorted and normalised (NormalizeSequences), then triangulated.
// *input (optional) receives the input counts.
RigTriangulation TriangulateSequence(const std::vector<Camera>& rig, const MultiViewSequence& sequence,
                                     const RigTriangulationOptions& options, InputStats* input = nullptr);

// Any keypoint layout: one (F,K,3) px array per camera (a detector's own
// keypoints, e.g. heels and toes), each keypoint triangulated on its own
// exactly as TriangulateSequence does a joint (blocks of 17, the rest of a
// block missing), on the rig's timeline (the cameras' time offsets).
// Returns (F,K,3) metres, NaN where missing; *stats (optional): per block.
JointArray TriangulateKeypoints(const std::vector<Camera>& rig, const std::vector<JointArray>& kp_px,
                                const RigTriangulationOptions& options,
                                std::vector<RigTriangulationStats>* stats = nullptr);

// `rig` in the order of the sequence's cameras (any world frame).
RigTriangulation TriangulateWithRig(const std::vector<Camera>& rig, const NormalizedSequence& sequence,
                                    const RigTriangulationOptions& options);

// Fills stats.* (but method) from pose/quality/views arrays.
RigTriangulationStats ComputeTriangulationStats(const JointArray& pose3d, const std::vector<float>& quality_px,
                                                const std::vector<uint8_t>& views_used, int num_cameras,
                                                int64_t views_offered);

}  // namespace tripose
