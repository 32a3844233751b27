// Time offsets between unsynchronised cameras, from the keypoints alone.
//
// Convention: camera c's frame f + offset_c shows the instant of the rig's
// frame f (camera 0's timeline; offset_0 = 0). A camera that started
// recording 2 frames earlier than camera 0 has offset +2.
//
// 1. Integer offsets (EstimateTimeOffsets): for every camera pair (a, b)
//    and every shift s in [-max, max] frames, the correspondences
//    (a at f, b at f + s) of up to max_frames frames are fitted by an
//    essential-matrix RANSAC (ransac_iterations samples, threshold
//    sampson_threshold_px / focal); the shift's cost is the MSAC cost of the
//    best model divided by its maximum (the weighted mean of
//    min(r^2, th^2) / th^2, r the Sampson distance): 0 when every keypoint
//    fits one epipolar geometry, 1 when none does. Keypoints of the same
//    instant fit one; keypoints of different instants do not, the more so
//    the faster the person moves. A pair's shift is the minimum when it is
//    distinct: its cost at most min_contrast x, and min_gap below, the
//    lowest cost at least 3 frames away; else the pair is ambiguous (a static pose, too few shared
//    keypoints) and left out. The offsets are the weighted least-squares
//    solution of o_b - o_a = s_ab over the pairs (camera 0 fixed), pairs
//    disagreeing with it by more than 1 frame dropped, rounded.
// 2. Sub-frame offsets (RefineSubframeOffsets), once a rig is known: per
//    camera, at the whole frame k nearest its offset, the signed Sampson
//    residuals r against the other cameras (the rig's essential matrices)
//    and their time derivative g (a 5-point Savitzky-Golay derivative of
//    the camera's keypoints); Gauss-Newton steps d = -sum w r g / sum w g^2
//    (inliers only), 3 sweeps over the cameras. A fraction within 3
//    standard errors (sandwich) of the whole frame, or below 0.05 frame, is
//    not applied.
// ShiftSequences applies offsets (linear interpolation; a frame whose
// neighbours are missing, or outside the recording, is missing).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "tripose/calib/observations.h"
#include "tripose/core/json.h"
#include "tripose/geometry/camera.h"

namespace tripose {

struct SyncOptions {
  double max_offset_s = 2.0;           // integer search over +-this, seconds
  double fps = 50.0;                   // frame rate of the sequences (Hz), for max_offset_s
  int max_frames = 300;                // frames per shift and pair (evenly spread over the overlap)
  int ransac_iterations = 200;         // essential-matrix samples per shift (fixed seed)
  double sampson_threshold_px = 10.0;  // MSAC truncation, px (divided by the pair's mean focal)
  double min_confidence = 0.3;         // keypoints below this confidence are not used
  double min_contrast = 0.8;           // the minimum's cost over the best cost >= 3 frames away, at most
  double min_gap = 0.05;               // and below it by at least this (costs are in [0, 1])
  int min_correspondences = 200;       // per pair and shift, fewer: the pair is not used
  int threads = 1;
  void Check() const;
};

struct SyncPair {
  int cam_a = 0, cam_b = 0;
  bool valid = false;     // a distinct minimum
  int shift = 0;          // frames: b's frame f + shift shows a's frame f
  double cost = 1.0;      // at the shift
  double contrast = 1.0;  // cost / lowest cost >= 3 frames away
  int64_t correspondences = 0;
  std::string failure;  // why not valid
};

struct SyncResult {
  std::vector<double> offset_frames;  // per camera (camera 0: 0)
  std::vector<char> determined;       // per camera: reached by a valid pair (camera 0: yes)
  std::vector<SyncPair> pairs;
  int max_shift = 0;  // the search range used, frames
  bool subframe = false;
  std::vector<std::string> warnings;
  double seconds = 0;
  bool AnyOffset() const;  // any |offset| > 1e-9
  std::string BriefReport() const;
  Json ToJson(const std::vector<Camera>& cameras) const;
};

// Integer offsets. Needs at least 2 cameras; an undetermined camera keeps 0
// and gets a warning.
SyncResult EstimateTimeOffsets(const std::vector<Camera>& intrinsics, const std::vector<NormalizedSequence>& sequences,
                               const SyncOptions& options);

// Refines result->offset_frames to sub-frame values with a calibrated rig
// (cam_from_world of `rig`; `sequences` as given, not shifted).
void RefineSubframeOffsets(const std::vector<Camera>& rig, const std::vector<NormalizedSequence>& sequences,
                           const SyncOptions& options, SyncResult* result);

// The sequences on the rig's timeline: camera c's frame f is its frame
// f + offset_frames[c] (linear interpolation between the two neighbours,
// confidence the smaller of theirs; missing when a neighbour is).
std::vector<NormalizedSequence> ShiftSequences(const std::vector<NormalizedSequence>& sequences,
                                               const std::vector<double>& offset_frames);
std::vector<MultiViewSequence> ShiftSequences(const std::vector<MultiViewSequence>& sequences,
                                              const std::vector<double>& offset_frames);

// The sequences on the rig's timeline: shifted by the cameras'
// time_offset_frames, or returned as they are when every offset is 0.
std::vector<MultiViewSequence> OnRigTimeline(const std::vector<Camera>& rig, std::vector<MultiViewSequence> sequences);
bool AnyTimeOffset(const std::vector<Camera>& rig);

}  // namespace tripose
