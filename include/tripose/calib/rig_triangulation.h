// Triangulation of every frame with a calibrated rig (the default method).
// Per frame and joint: every camera whose observation has confidence >=
// min_confidence contributes; confidence-weighted DLT, Gauss-Newton
// refinement of the weighted reprojection error, and RANSAC over views when
// there are >= 3 (geometry/triangulation.h TriangulateMultiView). The joint
// is missing (NaN) with fewer than min_views views or when it lands behind a
// camera. Reprojection errors are in pixels (undistorted, focal-scaled).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "tripose/calib/observations.h"
#include "tripose/core/joint_array.h"
#include "tripose/core/json.h"
#include "tripose/geometry/camera.h"
#include "tripose/geometry/triangulation.h"

namespace tripose {

struct RigTriangulationOptions {
  TriangulationOptions triangulation;  // refinement, view RANSAC (threshold px), min views
  double min_confidence = 0.05;        // observations below this confidence are not used
  int threads = 1;                     // frames are split over this many threads
  void Check() const;
};

struct RigTriangulationStats {
  int64_t frames = 0;
  int64_t frames_complete = 0;  // all 17 joints triangulated
  int64_t joints = 0, joints_triangulated = 0;
  double coverage = 0;                        // frames_complete / frames
  double joint_coverage = 0;                  // joints_triangulated / joints
  std::vector<int64_t> views_used_histogram;  // [k]: joints triangulated from k views
  int64_t views_rejected = 0;                 // observations offered but not used (view RANSAC)
  double reproj_median_px = 0, reproj_p90_px = 0, reproj_mean_px = 0;  // over triangulated joints
  std::string method;                                                  // "default" or "paper"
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

// In memory, from pixels: `rig` (calibrated cameras, in the order of
// sequence.kp2d_px) and one (F,17,3) keypoint array per camera; the keypoints
// are undistorted and normalised (NormalizeSequences), then triangulated.
// *input (optional) receives the input counts.
RigTriangulation TriangulateSequence(const std::vector<Camera>& rig, const MultiViewSequence& sequence,
                                     const RigTriangulationOptions& options, InputStats* input = nullptr);

// `rig` in the order of the sequence's cameras (any world frame).
RigTriangulation TriangulateWithRig(const std::vector<Camera>& rig, const NormalizedSequence& sequence,
                                    const RigTriangulationOptions& options);

// Fills stats.* (but method) from pose/quality/views arrays.
RigTriangulationStats ComputeTriangulationStats(const JointArray& pose3d, const std::vector<float>& quality_px,
                                                const std::vector<uint8_t>& views_used, int num_cameras,
                                                int64_t views_offered);

}  // namespace tripose
