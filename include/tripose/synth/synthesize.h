// Noisy multi-view 2D keypoints with ground truth from 3D motion: the one
// synthetic generator shared by tests, benchmarks and `tripose synth`.
//
// Per sequence: the 3D motion (metres, world Z up) is resampled to the output
// frame rate by linear interpolation of the joint positions, optionally
// moved so that its mean pelvis (x, y) lies under the rig's focus point
// (RigFocusPoint), truncated to max_frames, and projected through every
// camera with Camera::Project (distortion included). Then, per camera, frame
// and joint (an "observation"):
//   - behind the camera (depth < 0.05 m) or projecting outside the image:
//     missing, (NaN, NaN, 0);
//   - inside an occlusion run: runs start at random per (camera, joint) and
//     last dropout_min_s..dropout_max_s; dropout_fraction is the expected share
//     of observations inside runs. A run is either missing throughout
//     (probability dropout_missing_share) or degraded: 3x the pixel noise
//     (at least 2 px) and confidence U(0.05, 0.35);
//   - otherwise, with probability outlier_fraction, an outlier: "swap"
//     (share outlier_swap_share) puts the joint on its left/right partner's
//     projection (for the midline joints: a displacement of 15-40% of the
//     person's 2D height in a random direction), confidence U(0.3, 0.8), as
//     detectors are confidently wrong there; "uniform" draws the point
//     uniformly in the image, confidence U(0.05, 0.5);
//   - otherwise clean: Gaussian noise N(0, noise_px^2) per coordinate and
//     confidence U(0.90, 1.0) - 0.05 min(1, |error| / (3 noise_px)), so in
//     [0.85, 1.0] and lower for larger errors.
// Random streams are seeded from (seed, sequence index, camera index), so a
// camera's keypoints do not depend on the others.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "tripose/core/joint_array.h"
#include "tripose/core/person_track.h"
#include "tripose/geometry/camera.h"
#include "tripose/io/motion.h"

namespace tripose {

struct SynthesizeOptions {
  double fps = 50.0;                   // output frame rate (Hz); 0 keeps the motion's own
  double speed = 1.0;                  // playback speed of the motion, [0.1, 10]: 2 plays it twice as fast
                                       // (half the frames), the 3D interpolated linearly as for fps
  int max_frames = 0;                  // frames kept after resampling (0 = all)
  bool center_in_rig = true;           // move the mean pelvis (x, y) under the rig's focus point
  double noise_px = 0.0;               // Gaussian sigma per coordinate (px)
  double outlier_fraction = 0.0;       // share of in-view, non-occluded observations made outliers [0, 1]
  double outlier_swap_share = 0.5;     // share of outliers that are swap-style [0, 1]
  double dropout_fraction = 0.0;       // expected share of observations inside occlusion runs [0, 0.9]
  double dropout_min_s = 0.1;          // shortest occlusion run (s)
  double dropout_max_s = 1.0;          // longest occlusion run (s)
  double dropout_missing_share = 0.5;  // share of runs that are missing rather than degraded [0, 1]
  uint64_t seed = 1;                   // random seed
  // Unsynchronised cameras: camera c's frame f shows the instant of frame
  // f - time_offsets_frames[c] (calib/sync.h convention; fractions are
  // linear interpolation of the 3D). Empty: in sync.
  std::vector<double> time_offsets_frames;
  void Check() const;
};

struct SynthStats {
  int64_t observations = 0;      // frames x cameras x joints
  int64_t behind = 0;            // missing: behind a camera
  int64_t outside = 0;           // missing: outside the image
  int64_t dropout_missing = 0;   // missing: occlusion run
  int64_t dropout_degraded = 0;  // kept with low confidence in an occlusion run
  int64_t outliers_swap = 0;
  int64_t outliers_uniform = 0;
  int64_t clean = 0;
  int64_t occluded = 0;          // missing: behind a nearer person (scenes of several people)
  double clean_error_sq_sum = 0;  // sum of squared pixel errors (both coordinates) of clean points
  int64_t Visible() const { return observations - behind - outside; }
  int64_t Missing() const { return behind + outside + dropout_missing; }
  double CleanNoiseStdPx() const;  // empirical per-coordinate std of clean points
  void Add(const SynthStats& o);
  std::string BriefReport() const;
};

struct SynthSequence {
  std::string name;
  std::string source;               // where the motion came from
  double fps = 0;                   // of poses3d_world and the keypoints
  JointArray poses3d_world;         // (F,17,3) metres, world Z up, as placed in the rig
  std::vector<JointArray> kp2d_px;  // per camera (F,17,3): x px, y px, confidence
  SynthStats stats;
  // A scene of several people (SynthesizeScene); empty otherwise.
  std::vector<JointArray> people3d_world;         // per person (F,17,3)
  std::vector<std::vector<PersonTrack>> tracks;   // per camera: the importer's tracker on the shuffled detections
  std::vector<std::vector<int>> track_people;     // per camera: the true person of every track row (-1: none)
  int64_t track_switches = 0;  // track rows whose true person differs from the track's previous row's
};

// Linear interpolation of the joint positions from fps_in to fps_out: output
// frame k is at time k / fps_out, and the output covers the input's duration,
// F_out = floor((F_in - 1) * fps_out / fps_in) + 1.
JointArray ResampleJoints(const JointArray& in, double fps_in, double fps_out);

// Noise-free projection of world joints through a camera: (F,17,3) with
// confidence 1, or (NaN, NaN, 0) behind the camera / outside the image.
JointArray ProjectJoints(const Camera& camera, const JointArray& poses3d_world);

// `sequence_index` decorrelates the random streams of several sequences.
SynthSequence SynthesizeSequence(const MotionClip& motion, const std::vector<Camera>& rig,
                                 const SynthesizeOptions& options, int sequence_index = 0);

// Several people in one scene: person k moves as people[k], its path centred
// on the rig's focus point, turned by k x 360 / (N + 1) degrees about the
// vertical and moved 0.8 m x (k - (N-1)/2) sideways, so that walking paths
// cross. Each person is synthesised as above (own noise streams), cut to the
// shortest. Then, per camera and frame: a joint farther than 0.2 m behind a
// nearer person's pelvis depth and inside that person's 2D box (shrunk by
// 15%) is occluded (missing); a person with fewer than 5 joints left is not
// detected; the detections are shuffled (seeded) and tracked with the
// importer's tracker (io/people_tracking.h). kp2d_px is person 0's
// detections (a main pick that is right), poses3d_world person 0's poses.
SynthSequence SynthesizeScene(const std::vector<MotionClip>& people, const std::vector<Camera>& rig,
                              const SynthesizeOptions& options, int sequence_index = 0);

// Writes a capture (io/capture.h) with the keypoints and a ground_truth block
// (true extrinsics and world poses). All sequences must share one fps. Scenes
// of several people are written as a version 2 capture with every track and
// the true person of every track row (ground_truth.people).
void WriteSyntheticCapture(const std::string& dir, const std::vector<Camera>& rig,
                           const std::vector<SynthSequence>& sequences);

}  // namespace tripose
