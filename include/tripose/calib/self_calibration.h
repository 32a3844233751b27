// Self-calibration of a static rig from 2D keypoints alone (issue 3).
//
// Default method (`--method default`):
//   1. pool every frame's and joint's correspondences per camera pair
//      (pair_pose.h PoolCorrespondences; confidence-weighted, view filter
//      optional) and estimate one relative pose per pair (EstimatePairPose:
//      RANSAC 8-point on normalised coordinates + Sampson refinement);
//   2. one rig, world = camera 0 (rig_init.h: spanning tree + chordal
//      rotation averaging, positions by triangulation and resection);
//   3. bundle adjustment (bundle_adjustment.h) over at most ba_max_frames
//      frames (frames with >= 2 usable views, evenly spread), Huber loss,
//      confidence weights; round 2 drops observations above outlier_px and
//      re-solves;
//   4. metric scale from the bone-length prior (scale.h) on a triangulation
//      of the BA frames; the rig's translations are multiplied by it.
// Paper method (`--method paper`): paper_method.h per frame, aggregated per
//   pair (AggregatePaperPairs), made consistent with AverageRotations and
//   PositionsFromRelativeTranslations.
// Unrecoverable input (fewer than 2 cameras, a camera that never sees the
// person, a pair graph that does not connect, degenerate geometry) throws
// Error with a message that says which camera or pair and why.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "tripose/calib/bundle_adjustment.h"
#include "tripose/calib/observations.h"
#include "tripose/calib/pair_pose.h"
#include "tripose/calib/paper_method.h"
#include "tripose/calib/rig_init.h"
#include "tripose/calib/scale.h"
#include "tripose/calib/sync.h"
#include "tripose/core/json.h"
#include "tripose/geometry/camera.h"

namespace tripose {

enum class CalibrationMethod { kDefault, kPaper };
const char* CalibrationMethodName(CalibrationMethod m);
// "default" | "paper"; throws Error naming `where` otherwise.
CalibrationMethod ParseCalibrationMethod(const std::string& name, const std::string& where);

// How guessed focal lengths are estimated: kShared, one focal for the
// guessed cameras of one model (same image size and guess); kPerCamera, one
// each; kAuto, both, and per camera only when its rig reprojects better by
// more than focal_model_margin (a short or static recording cannot tell
// four focal lengths apart, one it can).
enum class FocalModel { kAuto, kShared, kPerCamera };
const char* FocalModelName(FocalModel m);
// "auto" | "shared" | "per-camera"; throws Error naming `where` otherwise.
FocalModel ParseFocalModel(const std::string& name, const std::string& where);

// Time offsets between the cameras (calib/sync.h): kNone, the sequences are
// in sync; kAuto, integer offsets from the keypoints, the calibration on the
// shifted sequences, sub-frame offsets with its rig (and the calibration
// again when one moved by more than 0.1 frame); kGiven, sync_offsets_frames.
enum class SyncMode { kNone, kAuto, kGiven };
// "auto" | "none"; throws Error naming `where` otherwise.
SyncMode ParseSyncMode(const std::string& name, const std::string& where);

struct SelfCalibrationOptions {
  CalibrationMethod method = CalibrationMethod::kDefault;
  PoolingOptions pooling;  // default method: which observations are pooled
  PairPoseOptions pair;    // default method: pooled pair RANSAC + refinement
  RigInitOptions rig_init;
  BundleAdjustmentOptions ba;
  // Default method: refine the focal lengths in the bundle adjustment when
  // any camera's is a guess (Camera::focal_is_guess), even without
  // ba.refine_focal; the refined cameras are no longer guesses.
  bool refine_guessed_focal = true;
  // Guessed focal lengths, default method: first try common factors of the
  // guess from 1/focal_search_range to focal_search_range
  // (focal_search_steps, log-spaced; 0: no search) on focal_search_frames
  // frames, and start the full solve from the one whose rig reprojects best.
  int focal_search_steps = 9;
  double focal_search_range = 2.0;
  int focal_search_frames = 300;
  // Then whole passes (pairs, rig, BA) from the last pass's focal lengths
  // until none moves by more than this fraction, at most focal_max_passes.
  double focal_pass_tolerance = 0.01;
  int focal_max_passes = 5;
  FocalModel focal_model = FocalModel::kAuto;
  double focal_model_margin = 0.02;  // kAuto: per camera needs a rig score lower by this fraction
  int ba_max_frames = 600;               // BA frames (evenly spread over the capture); 0: no BA
  int ba_rounds = 3;                     // solves; each after the first drops outliers first
  double outlier_px = 0.0;               // round 2+: drop observations above this px; 0: max(12, 6 robust sigmas)
  // Default method: the camera parameters' covariance after the last BA
  // round (BundleAdjustmentSummary::rotation_sigma_deg, focal_sigma_rel).
  bool uncertainty = true;
  // Default method with given focal lengths: also solve the last BA with
  // the focal free, and warn when the keypoints pull a focal away by more
  // than kFocalPullMin and 3 sigmas (result.focal_pull).
  bool check_given_focal = true;
  SyncMode sync_mode = SyncMode::kNone;
  SyncOptions sync;                         // kAuto: the search (its fps from the capture)
  bool sync_subframe = true;                // kAuto: refine to sub-frame offsets
  std::vector<double> sync_offsets_frames;  // kGiven: per camera (calib/sync.h convention)
  ScaleOptions scale;                    // bone-length prior
  PaperOptions paper;                    // paper method
  int min_observations_per_camera = 50;  // fewer usable keypoints: "camera never sees the person"
  int threads = 1;                       // worker threads (Ceres, pair estimation, triangulation)
  std::function<void(const std::string&)> log;  // progress lines; null: silent
  void Check() const;
};

struct SelfCalibrationResult {
  CalibrationMethod method = CalibrationMethod::kDefault;
  std::vector<Camera> cameras;  // intrinsics (focal refined with refine_focal) + cam_from_world, metres
  std::string scale_source;     // e.g. "bone-length prior (H36M mean), 12345 bones"
  InputStats input;
  std::vector<PairPoseResult> pairs;            // default method (inlier masks dropped)
  std::vector<PaperPairAggregate> paper_pairs;  // paper method
  // Paper method: every sequence's per-frame solutions, under its
  // PaperSequenceKey (for `triangulate --method paper`, in the same process
  // or through the file `calibrate` writes beside the cameras).
  PaperFrameCache paper_frames;
  std::vector<int> tree_parent;
  BundleAdjustmentSummary ba;
  int64_t ba_frames = 0;
  int64_t ba_observations_dropped = 0;
  ScaleEstimate scale;
  double reproj_median_px = 0, reproj_p90_px = 0;  // over the BA (or paper) observations, final rig
  std::vector<double> camera_reproj_median_px;     // per camera
  double seconds = 0;
  std::vector<std::pair<std::string, double>> timing;  // stage -> seconds
  // What the tool cannot vouch for, one sentence each (CalibrationWarnings);
  // also in Summary()["warnings"]. `calibrate --strict` exits non-zero on any.
  std::vector<std::string> warnings;
  bool focal_refined = false;  // the BA refined the focal lengths (ba.refine_focal, or a guessed focal)
  std::vector<double> focal_guess_px;                     // per camera: the guessed focal, 0 when it was given
  std::vector<std::pair<double, double>> focal_search;    // (factor of the guess, rig score px), when searched
  double focal_search_factor = 1.0;                       // the factor the full solve started from
  // The BA covariance is scaled by this (>= 1) for errors that persist over
  // frames (1 + 2 sum of the residuals' autocorrelations); ba's sigmas
  // include it.
  double uncertainty_inflation = 1.0;
  // check_given_focal: per camera, the focal change the keypoints ask for
  // (fraction; NaN when not checked) and its 1 sigma.
  std::vector<double> focal_pull, focal_pull_sigma;
  bool synced = false;  // time offsets were estimated or given (sync; cameras[c].time_offset_frames)
  SyncResult sync;
  int focal_passes = 0;                                   // whole solves after the search (0: no search)
  FocalModel focal_model_used = FocalModel::kPerCamera;   // when searched: the model kept
  double focal_score_shared_px = 0, focal_score_per_camera_px = 0;  // kAuto: the two rigs' scores (RigScorePx)
  // One line per camera: the mean inlier ratio of its pairs (default
  // method), its reprojection median, its focal (and whether it was
  // refined). Also Summary()["per_camera"].
  std::string QualityTable() const;
  Json Summary() const;  // the cameras file's "summary" block
  std::string BriefReport() const;
};

SelfCalibrationResult SelfCalibrate(const std::vector<Camera>& intrinsics,
                                    const std::vector<MultiViewSequence>& sequences,
                                    const SelfCalibrationOptions& options);
// Same on already normalised sequences. Throws Error with the reason when
// the observations cannot give a rig.
SelfCalibrationResult SelfCalibrateNormalized(const std::vector<Camera>& intrinsics,
                                              const std::vector<NormalizedSequence>& sequences,
                                              const SelfCalibrationOptions& options, const InputStats* input = nullptr);
// The same without exceptions for the outcomes of the data (for loops over
// many small problems, such as the per-frame path): false with the reason in
// *failure. Bad options still throw Error.
bool TrySelfCalibrateNormalized(const std::vector<Camera>& intrinsics, const std::vector<NormalizedSequence>& sequences,
                                const SelfCalibrationOptions& options, const InputStats* input,
                                SelfCalibrationResult* result, std::string* failure);

// The warnings of a finished calibration (TrySelfCalibrateNormalized fills
// result.warnings with them):
//  - too few frames with two usable views (< kMinVarietyFrames): the pair
//    poses are not determined well by so little motion;
//  - default method, >= 3 cameras: a camera whose pairs' mean inlier ratio
//    is below 0.8 x the median of the other pairs' (its keypoints may follow
//    another person, or its name/order may be wrong);
//  - paper method: a pair solved from fewer than 10 frames, a pair whose
//    per-frame rotations spread by more than kMaxPaperSpreadDeg around
//    their mean, a reprojection median above kMaxPaperReprojPx;
//  - the metric scale from the H36M mean-bone prior (no bone lengths given).
//  - default method, given focal lengths: one the keypoints pull away by
//    more than kFocalPullMin and 3 sigmas (check_given_focal);
//  - default method, from the BA covariance (scaled for errors that persist
//    over frames): an estimated focal more uncertain than kMaxFocalSigma, a
//    camera rotation more uncertain than kMaxRotationSigmaDeg or 3x the
//    others' median, a covariance that could not be computed;
constexpr int64_t kMinVarietyFrames = 200;
constexpr double kMaxFocalSigma = 0.02;       // 1 sigma, fraction of the focal
constexpr double kMaxRotationSigmaDeg = 1.0;  // 1 sigma, degrees
constexpr double kFocalPullMin = 0.03;        // a given focal the keypoints move by more: a warning
constexpr double kMaxPaperSpreadDeg = 5.0;    // paper method: per-frame rotations' median distance to their mean
constexpr double kMaxPaperReprojPx = 20.0;    // paper method: reprojection median of the final rig
std::vector<std::string> CalibrationWarnings(const SelfCalibrationResult& result,
                                             const std::vector<NormalizedSequence>& sequences,
                                             const SelfCalibrationOptions& options);

// Moving cameras (`--per-frame`): the default method on every frame on its
// own (17 correspondences per pair, a small BA, its own bone scale), then
// the frame's triangulation with the cameras that have >= 8 keypoints.
// pose3d_world of frame f is in frame f's camera 0. Frames that cannot be
// solved, or where camera 0 does not take part, are NaN.
RigTriangulation PerFrameTriangulation(const std::vector<Camera>& intrinsics, const NormalizedSequence& sequence,
                                       const SelfCalibrationOptions& options, const RigTriangulationOptions& tri);

}  // namespace tripose
