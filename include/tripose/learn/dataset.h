// Training windows for the lifters, built from a capture (io/capture.h) and a
// triangulation directory (the output of `tripose triangulate`).
//
// Inputs on disk:
//   CAPTURE/capture.json + keypoints       2D detections, pixels (F,17,3)
//   TRIANG_DIR/<seq>/<camera>.pose3d_cam.npy  float32 (F,17,3), metres, in that
//                                          camera's frame, NaN where missing
//   CAMERAS.json ("tripose-cameras")       the calibrated rig: cam_from_world R
//
// One sample is (sequence, centre frame f, camera i). It carries
//   - the window of T = 2h+1 frames f-h..f+h of camera i's 2D keypoints,
//     normalised as in VideoPose3D: u' = 2u/w - 1, v' = 2v/w - h_img/w (image
//     width w, height h_img: x spans [-1, 1], y is scaled by the same factor,
//     aspect kept). Missing joints are 0 with mask 0. Frames outside the
//     sequence repeat the first/last frame (edge padding);
//   - the target: the triangulated pose of the centre frame in camera i,
//     root-relative (joint 0 subtracted), with a per-joint validity mask
//     (joint and root finite);
//   - the centre-frame 2D of every camera v of the capture (same
//     normalisation, by v's own width) with joint masks, a view-present flag
//     and the relative rotation R_{i->v} = R_v R_i^T from CAMERAS.json
//     (identity for v == i), for the multi-view re-projection loss;
//   - optionally the windows of every view (for the camera-correction net);
//   - optionally (supervised training and evaluation only) the ground-truth
//     pose in camera i, root-relative, from the capture's ground_truth block.
//     Nothing else in this file reads the ground truth.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <torch/types.h>

#include "tripose/core/joint_array.h"
#include "tripose/core/random.h"
#include "tripose/io/capture.h"

namespace tripose {

// Which samples a dataset keeps.
enum class SampleFilter {
  kVisible2d,        // the centre frame of camera i has >= min_visible_joints 2D joints
  kValidTarget,      // ... and a triangulated root-relative target with >= min_valid_joints joints
  kValidGroundTruth  // ... and a complete ground-truth pose
};

struct WindowDatasetOptions {
  std::string capture_dir;             // CAPTURE (capture.json)
  std::vector<std::string> sequences;  // sequence names to use (non-empty)
  std::vector<std::string> cameras;    // camera names giving samples; empty: every camera
  int64_t window = 27;                 // frames per window (odd, >= 1)
  bool causal = false;                 // windows f-T+1..f (past only) instead of f-h..f+h
  // TRIANG_DIR; empty: no triangulated targets. For a capture with every
  // person, the 2D of each person comes from the triangulation
  // (<seq>[/p<k>]/<camera>.kp2d.npy, the matched tracks) and every person
  // triangulated there gives samples (people = true; not with
  // load_ground_truth, whose truth is the main person's).
  std::string triangulation_dir;
  bool people = true;
  std::string cameras_file;            // CAMERAS.json with cam_from_world R; empty: no rotations
  bool load_ground_truth = false;      // read ground_truth (supervised training / evaluation only)
  bool load_view_windows = false;      // also batch the windows of every view (camera-correction net)
  SampleFilter filter = SampleFilter::kVisible2d;
  int min_visible_joints = 1;  // 2D joints needed in the centre frame, [1, 17]
  int min_valid_joints = 1;    // triangulated joints needed for kValidTarget, [1, 17]
  int min_view_joints = 8;     // 2D joints for a view to count as present in L_R, [1, 17]
  void Check() const;
};

// Where a sample comes from.
struct SampleRef {
  int32_t sequence = 0;  // index into WindowDataset::sequence_names()
  int32_t camera = 0;    // index into the capture's cameras
  int64_t frame = 0;     // centre frame
};

struct WindowBatch {
  torch::Tensor kp2d;               // (B,T,17,2) float32 normalised 2D of camera i, 0 where missing
  torch::Tensor kp2d_mask;          // (B,T,17) float32 1 = detected
  torch::Tensor kp2d_conf;          // (B,T,17) float32 detector confidence in [0, 1], 0 where missing
  torch::Tensor target3d;           // (B,17,3) triangulated, root-relative, metres, camera i; 0 where invalid
  torch::Tensor target_mask;        // (B,17) float32
  torch::Tensor views2d;            // (B,V,17,2) centre-frame 2D of every camera (normalised by its width)
  torch::Tensor views_mask;         // (B,V,17) float32
  torch::Tensor views_conf;         // (B,V,17) float32 confidence in [0, 1], 0 where missing
  torch::Tensor view_present;       // (B,V) float32: view has >= min_view_joints joints (includes i)
  torch::Tensor rot_i_to_v;         // (B,V,3,3) float32 R_v R_i^T (identity when no rig was given)
  torch::Tensor view_index;         // (B) int64: i
  torch::Tensor view_windows;       // (B,V,T,17,2) when load_view_windows, else undefined
  torch::Tensor view_windows_mask;  // (B,V,T,17)
  torch::Tensor gt3d;               // (B,17,3) ground truth, root-relative, camera i (when loaded)
  torch::Tensor gt_mask;            // (B,17)
  std::vector<SampleRef> refs;
  int64_t size() const { return static_cast<int64_t>(refs.size()); }
};

// Normalises pixel keypoints (F,17,3) by the image width (see above).
// `xy` gets F*17*2 values, `mask` F*17 (1 = finite and confidence > 0).
// `conf` (optional) gets F*17 confidences clipped to [0, 1], 0 where the
// mask is 0.
void NormalizeKeypoints(const JointArray& kp2d_px, int width, int height, std::vector<float>* xy,
                        std::vector<float>* mask, std::vector<float>* conf = nullptr);

// Windows of `window` frames centred on frames [begin, end) of a normalised
// sequence of `frames` frames (xy as from NormalizeKeypoints), edge padded:
// returns (end-begin, window, 17, 2) float32.
// causal: windows f-window+1..f ending at each frame (first frame repeated).
torch::Tensor MakeWindows(const std::vector<float>& xy, int64_t frames, int64_t begin, int64_t end, int64_t window,
                          bool causal = false);
// The same windows of a per-joint channel (F*17 values, e.g. the
// confidences): (end-begin, window, 17).
torch::Tensor MakeJointWindows(const std::vector<float>& values, int64_t frames, int64_t begin, int64_t end,
                               int64_t window, bool causal = false);

// Root-relative (joint 0 subtracted) copy with a joint mask: a joint is valid
// when it and the root are finite; invalid joints become 0.
void RootRelativeWithMask(const JointArray& pose3d, std::vector<float>* rel, std::vector<float>* mask);

class WindowDataset {
 public:
  explicit WindowDataset(const WindowDatasetOptions& options);

  int64_t size() const { return static_cast<int64_t>(samples_.size()); }
  int64_t window() const { return options_.window; }
  int num_views() const { return static_cast<int>(capture_.cameras.size()); }
  bool has_triangulation() const { return !options_.triangulation_dir.empty(); }
  bool has_rotations() const { return has_rotations_; }
  bool has_ground_truth() const { return options_.load_ground_truth; }
  const WindowDatasetOptions& options() const { return options_; }
  const Capture& capture() const { return capture_; }
  // The dataset's sequences: the options' names, then "<seq>/p<k>" for every
  // further person k the triangulation holds (a capture with every person).
  const std::vector<std::string>& sequence_names() const { return entry_names_; }
  const SampleRef& sample(int64_t k) const { return samples_[static_cast<size_t>(k)]; }
  // cam_from_world rotation of capture camera c (identity without a rig).
  const Eigen::Matrix3d& rotation(int c) const { return rotations_[static_cast<size_t>(c)]; }
  // Samples dropped by the filter, and a one-line description.
  int64_t dropped() const { return dropped_; }
  std::string BriefReport() const;

  // Builds the batch of the given sample indices (each in [0, size())).
  // `speeds` (empty, or one per sample, each in (0, 10]): playback-speed
  // augmentation. Sample n's window is the motion replayed `speeds[n]`
  // times as fast around its centre frame: window frame t shows sequence
  // frame centre + speed (t - h) (h = T/2, or T-1 when causal), linearly
  // interpolated between the two frames around it (a joint missing in
  // either takes the nearer frame's value and mask) and clamped to the
  // sequence. Only the windows change (camera i's and, when loaded, every
  // view's); the centre frame, its targets and its views are the same. A
  // speed of exactly 1 gives the batch without augmentation, bit for bit.
  WindowBatch Batch(const std::vector<int64_t>& indices, const std::vector<double>& speeds = {}) const;
  // Only the 2D windows of camera i: (B,T,17,2), as WindowBatch::kp2d;
  // `conf` (optional) gets their confidences (B,T,17), as kp2d_conf.
  torch::Tensor Windows(const std::vector<int64_t>& indices, torch::Tensor* conf = nullptr) const;
  // The windows centred on `length` consecutive frames f-length/2 ..
  // f+length/2 around each sample's frame (clamped to the sequence), same
  // camera: (B, length, T, 17, 2). For the motion critic (up3d).
  // `conf` (optional) gets (B, length, T, 17).
  torch::Tensor ConsecutiveWindows(const std::vector<int64_t>& indices, int64_t length,
                                   torch::Tensor* conf = nullptr) const;

  // The reference pose of sample k for validation: ground truth when loaded,
  // else the triangulation (root-relative, metres, camera i; NaN where invalid).
  void ReferencePose(int64_t k, float out[kNumJoints * 3]) const;

 private:
  struct View {
    bool present = false;       // keypoints exist for this (sequence, camera)
    std::vector<float> xy;      // F*17*2
    std::vector<float> mask;    // F*17
    std::vector<float> conf;    // F*17, in [0, 1], 0 where mask is 0
    std::vector<float> target;  // F*17*3 root-relative (triangulation)
    std::vector<float> target_mask;
    std::vector<float> gt;  // F*17*3 root-relative (ground truth)
    std::vector<float> gt_mask;
    std::vector<int8_t> centre_present;  // per frame: >= min_view_joints joints
    // Frame g of this view's 2D shows rig frame g - shift: the rounded time
    // offset of an unsynchronised camera (cameras file), 0 for 2D already on
    // the rig's timeline (the matched tracks of a capture with every person).
    // target and gt are indexed like the 2D (their instants shifted to it).
    int64_t shift = 0;
  };
  const View& view(int s, int c) const { return views_[static_cast<size_t>(s) * capture_.cameras.size() + c]; }
  void FillWindow(const View& v, int64_t frames, int64_t centre, float* xy, float* mask, float* conf = nullptr,
                  double speed = 1.0) const;

  WindowDatasetOptions options_;
  Capture capture_;
  std::vector<int> seq_index_;  // dataset sequence -> capture sequence
  std::vector<std::string> entry_names_;
  std::vector<int64_t> seq_frames_;
  std::vector<View> views_;  // [sequence][camera]
  std::vector<Eigen::Matrix3d> rotations_;
  bool has_rotations_ = false;
  std::vector<double> offsets_;  // per camera: time_offset_frames of the cameras file (0 without one)
  std::vector<SampleRef> samples_;
  int64_t dropped_ = 0;
};

// Deterministic per-epoch permutations: epoch e's order depends only on
// (seed, e), so a resumed run regenerates exactly the order it was in.
// Uses SplitMix64 and a Fisher-Yates shuffle written here (std::shuffle and
// the std distributions differ between standard libraries).
class DataOrder {
 public:
  DataOrder(uint64_t seed, int64_t size) : seed_(seed), size_(size) {}
  std::vector<int64_t> Epoch(int64_t epoch) const;
  int64_t size() const { return size_; }

 private:
  uint64_t seed_;
  int64_t size_;
};


// Unpaired 3D poses for the adversarial prior (up3d): root-relative poses in
// a virtual camera frame. World poses (Z up, metres) are turned into camera
// coordinates (x right, y down, z forward) by a random yaw about the vertical
// and a pitch in [pitch_min_deg, pitch_max_deg] (camera looking down), so the
// prior does not depend on any camera of the training data.
struct UnpairedPoseOptions {
  double pitch_min_deg = 0.0;   // degrees, downward tilt of the virtual camera
  double pitch_max_deg = 20.0;  // degrees
  void Check() const;
};

class UnpairedPoses {
 public:
  UnpairedPoses() = default;
  // Adds a motion: (F,17,3) world poses in metres, Z up. Frames with a
  // non-finite joint are skipped (runs of consecutive frames are kept apart).
  void AddWorldMotion(const JointArray& poses3d_world);
  // The ground truth world poses of `sequences` of a capture (never the
  // training or validation sequences: the caller checks).
  void AddCaptureSequences(const Capture& capture, const std::vector<std::string>& sequences);
  int64_t frames() const;
  // `count` runs of `length` consecutive poses in virtual camera frames,
  // root-relative: (count, length, 17, 3). Random choices come from `rng`.
  torch::Tensor Sample(int64_t count, int64_t length, SplitMix64* rng, const UnpairedPoseOptions& options) const;

 private:
  std::vector<std::vector<float>> runs_;  // each: n*17*3 world, root-relative
};

}  // namespace tripose
