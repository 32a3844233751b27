// The paper's per-frame self-calibration, our baseline (`--method paper`).
//
// For every frame and every pair of cameras (a < b) whose views pass the
// view filter (view_filter.h):
//   1. F from the 17 correspondences: the normalised 8-point algorithm
//      (Hartley 1997) in RANSAC, Sampson distance, threshold 3 / (f_a + f_b)
//      in normalised coordinates (i.e. 3 px spread over the two focals),
//      confidence 0.999, adaptive stopping, then one 8-point refit on the
//      inliers (kept when its MSAC score is not worse);
//   2. E = K_b^T F K_a. The correspondences are already normalised
//      (K^-1 applied, undistorted), so F is E up to the essential-manifold
//      projection (singular values (s, s, 0));
//   3. the four (R, t) of E and the cheirality test (most points in front);
//   4. Hartley-Sturm optimal triangulation of the 17 joints in camera a's
//      frame with a unit baseline (fast_triangulation.h);
//   5. the scale: the skeleton is rescaled so that the sum of its bone lengths
//      equals the prior's (scale.h), which also makes t metric.
//
// Combining the pairs of one frame: the frame's reference camera r is the
// lowest-index camera in a valid pair; its pose (in camera r) is the mean of
// the scaled poses of the valid pairs (r, b). A rig for `calibrate --method
// paper` is the robust mean over frames of each pair's relative rotation and
// metric translation, made consistent by rig_init.h (world = camera 0).
//
// The per-pair work runs on fixed-size matrices and no allocation
// (calib/paper_benchmark.cc measures it against OpenCV's findFundamentalMat +
// recoverPose + correctMatches + triangulatePoints).
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "tripose/calib/observations.h"
#include "tripose/calib/view_filter.h"
#include "tripose/core/skeleton.h"
#include "tripose/geometry/camera.h"

namespace tripose {

struct PaperOptions {
  bool use_view_filter = true;  // apply the 0.8 / 0.7 view filter
  ViewFilterOptions view_filter;
  double ransac_threshold_px = 3.0;    // Sampson threshold = this / (f_a + f_b), normalised units
  double ransac_confidence = 0.999;    // adaptive stopping confidence
  int ransac_max_iterations = 1000;    // hard cap on RANSAC iterations per pair
  bool ransac_batch = true;            // minimal samples solved 4 at a time (SIMD); false: one by one (same samples, same result to rounding)
  int min_inliers = 12;                // a pair with fewer RANSAC inliers (of 17) is not valid
  uint64_t seed = 1;                   // sampling seed (mixed with the frame index)
  std::vector<double> bone_lengths_m;  // prior, one per H36mBones(); empty: H36M means
  void Check() const;                  // throws Error on a bad value
};

// One camera pair of one frame.
struct PaperPair {
  int cam_a = 0, cam_b = 0;  // a < b
  bool valid = false;        // false: too few inliers, no cheirality solution, or no scale
  Eigen::Matrix3d b_from_a_R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d b_from_a_t = Eigen::Vector3d::Zero();  // metres (after the bone-prior scaling)
  double scale = 0.0;                                    // metres per unit baseline
  int num_inliers = 0;                                   // RANSAC inliers of the 17 joints
  int iterations = 0;                                    // RANSAC iterations
  Eigen::Matrix<double, 3, kNumJoints> pose3d_a;         // joints in camera a, metres
};

struct PaperFrame {
  std::vector<char> view_passes;  // per camera: passed the view filter
  std::vector<PaperPair> pairs;   // every pair (a < b) of passing views, valid or not
  int reference_camera = -1;      // lowest-index camera in a valid pair; -1: none
  // Mean of the valid pairs (reference, b), in the reference camera, metres.
  Eigen::Matrix<double, 3, kNumJoints> pose3d_ref;
  int pairs_used = 0;  // pairs averaged into pose3d_ref
};

// Solves the pairs of one frame. Construct once per thread and reuse.
class PaperFrameSolver {
 public:
  PaperFrameSolver(const std::vector<Camera>& cameras, const PaperOptions& options);
  // `frame` is a 17 x num_cameras block of normalised observations
  // (NormalizedSequence::frame()); `frame_seed` varies the RANSAC sampling.
  void Solve(const NormalizedObs* frame, uint64_t frame_seed, PaperFrame* out) const;
  int num_cameras() const { return static_cast<int>(focal_px_.size()); }

 private:
  PaperOptions options_;
  std::vector<double> focal_px_;
  std::vector<double> prior_;
};

// One pair on its own: n (8..17) normalised correspondences of the joints
// joint_ids[0..n) (a joint not listed is NaN in pose3d_a). `threshold` is
// the Sampson threshold in normalised units, `prior` the bone lengths.
// Returns pair->valid.
bool SolvePaperPair(const Eigen::Vector2d* xa, const Eigen::Vector2d* xb, const int* joint_ids, int n, double threshold,
                    const PaperOptions& options, const std::vector<double>& prior, uint64_t seed, PaperPair* pair);

}  // namespace tripose

#include "tripose/calib/rig_triangulation.h"

namespace tripose {

// Runs the solver on every frame of every sequence (threads split frames).
// results[s][f] is frame f of sequence s.
// `progress` (optional) is called from one worker thread at most every tenth
// of the frames, with the frames solved so far and the total.
std::vector<std::vector<PaperFrame>> SolvePaperFrames(
    const std::vector<Camera>& cameras, const std::vector<NormalizedSequence>& sequences, const PaperOptions& options,
    int threads, const std::function<void(int64_t done, int64_t total)>& progress = nullptr);

// A digest (64-bit) of everything one sequence's per-frame solutions depend
// on: its normalised observations (so the intrinsics and undistortion that
// made them), its frame and camera counts, each camera's mean focal (the
// RANSAC threshold) and every option. Not the extrinsics: the solutions are
// relative poses and poses in the reference camera.
uint64_t PaperSequenceKey(const std::vector<Camera>& cameras, const NormalizedSequence& sequence,
                          const PaperOptions& options);

// The per-frame solutions of `calibrate --method paper`, kept so that
// `triangulate --method paper` with that rig does not solve every frame
// again. Each sequence is stored under its PaperSequenceKey, with what
// PaperTriangulation reads (the reference camera, its pose, the valid pairs
// from it); a sequence whose key is not there is solved afresh. The file
// (CachePath(cameras file)) is binary, versioned and checksummed; a file
// that does not read back whole is ignored, never half used.
class PaperFrameCache {
 public:
  // "<cameras file without .json>.paper-frames.bin", beside it.
  static std::string CachePath(const std::string& cameras_path);
  void Add(uint64_t key, const std::vector<PaperFrame>& frames);
  // Null when the key is absent.
  const std::vector<PaperFrame>* Find(uint64_t key) const;
  size_t size() const { return entries_.size(); }
  void Write(const std::string& path, int num_cameras) const;  // atomic; throws Error on I/O failure
  // False (cache left empty, the reason in *why) for a missing, truncated,
  // corrupt or foreign file or another camera count.
  bool Read(const std::string& path, int num_cameras, std::string* why);

 private:
  std::vector<std::pair<uint64_t, std::vector<PaperFrame>>> entries_;
};

// Solves the frames of `sequence`, or takes them from `cache` when it holds
// the sequence's key (*reused says which).
std::vector<PaperFrame> SolveOrReusePaperFrames(const std::vector<Camera>& cameras, const NormalizedSequence& sequence,
                                                const PaperOptions& options, int threads,
                                                const PaperFrameCache* cache, bool* reused);

// Per-pair aggregate of the per-frame relative poses.
struct PaperPairAggregate {
  int cam_a = 0, cam_b = 0;
  int64_t frames_valid = 0;                                  // frames where the pair was valid
  Eigen::Matrix3d b_from_a_R = Eigen::Matrix3d::Identity();  // robust chordal mean
  Eigen::Vector3d b_from_a_t = Eigen::Vector3d::Zero();      // median per axis, metres
  double rotation_spread_deg = 0;                            // median angle of the per-frame rotations to the mean
};
// Rotations: chordal mean, then the mean of the frames within 3 median
// deviations (at least 2 degrees) of it.
std::vector<PaperPairAggregate> AggregatePaperPairs(int num_cameras,
                                                    const std::vector<std::vector<PaperFrame>>& frames);

// The paper method's per-frame 3D: each frame's pose3d_ref (reference camera
// r) mapped to the world with the rig: X_w = R_r^T (X_r - t_r). Quality is
// the mean reprojection error (px) into the views of the pairs used, with
// the frame's own relative poses; views_used is 1 + pairs used.
RigTriangulation PaperTriangulation(const std::vector<Camera>& rig, const std::vector<PaperFrame>& frames,
                                    const NormalizedSequence& sequence);

}  // namespace tripose
