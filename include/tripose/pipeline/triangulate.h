// `tripose triangulate CAPTURE [--cameras CAMERAS.json] --out TRIANG_DIR
//  [--method paper|default]`: 3D poses of every frame from the 2D keypoints.
// Without --cameras it calibrates first (RunCalibrateImpl, same method) and
// also writes TRIANG_DIR/cameras.json.
//
// Outputs (all atomic):
//   TRIANG_DIR/triangulation.json           per sequence: coverage, views-used
//                                           histogram, reprojection stats, method
//   TRIANG_DIR/<seq>/pose3d_world.npy       float32 (F,17,3) metres, world = the rig's
//                                           world (camera 0), NaN where missing
//   TRIANG_DIR/<seq>/<camera>.pose3d_cam.npy float32 (F,17,3) metres in that camera
//   TRIANG_DIR/<seq>/quality.npy            float32 (F,17) mean reprojection error of
//                                           the views used, px, NaN where missing
//   TRIANG_DIR/<seq>/views_used.npy         float32 (F,17) number of views used (0: missing)
//   TRIANG_DIR/<seq>/p<k>/...               a capture with every person (version 2): the same
//                                           files for each person k seen by 2+ cameras, matched
//                                           across the cameras with the rig, frame by frame
//                                           (calib/people_matching.h); person 0 (the most
//                                           detections) is also <seq>/ itself; each such
//                                           folder also has <camera>.kp2d.npy, the person's
//                                           matched 2D (F,17,3) on the rig's timeline (the
//                                           lifter's input for that person, learn/dataset.h)
//
// Methods (calib/rig_triangulation.h, calib/paper_method.h):
//   default: per frame and joint, confidence-weighted DLT over every usable
//            view, Gauss-Newton refinement, RANSAC over views (>= 3 views).
//   paper:   per frame, per pair of views passing the 0.8/0.7 view filter, the
//            frame's own relative pose (8-point RANSAC, E, cheirality),
//            Hartley-Sturm triangulation, scaled to the bone-length prior;
//            the frame's pose is the mean of the pairs with the reference
//            camera (the lowest-index camera in a valid pair), mapped to the
//            world with the rig.
//   --per-frame (default method only): the rig is re-estimated for every
//            frame (moving cameras), see calib/self_calibration.h.
//
// Sharding by sequence (`--shard i/N`, or `--shard env` for RANK/WORLD_SIZE):
// N processes (on one machine or several sharing TRIANG_DIR) each
// triangulate a disjoint set of sequences, balanced by frame count
// (AssignShards), with the same rig (--cameras is required, so that every
// shard has the same world). Shard i writes its sequences' files and
// TRIANG_DIR/triangulation.shard-i-of-N.json (its report); the shard that
// finds all N shard reports of the same run present writes the merged
// TRIANG_DIR/triangulation.json (MergeTriangulationShards), equal to the
// report of one process but for "seconds" and a "shards" field. Every file
// is written atomically.
#pragma once

#include <string>
#include <vector>

#include "tripose/calib/rig_triangulation.h"
#include "tripose/calib/self_calibration.h"
#include "tripose/core/joint_array.h"
#include "tripose/core/json.h"
#include "tripose/geometry/camera.h"
#include "tripose/pipeline/calibrate.h"

namespace tripose {

struct TriangulateOptions {
  std::string capture_dir;                // capture directory (capture.json)
  std::string cameras_path;               // CAMERAS.json; empty: self-calibrate first
  std::string out_dir;                    // TRIANG_DIR; empty: do not write files (results in memory only)
  std::string config_toml;                // written as out_dir/triangulate_config.toml with the result (empty: none)
  SelfCalibrationOptions calib;           // method, calibration settings and threads (calib.method also picks
                                          // the per-frame triangulation)
  // Time offsets: "auto" (with --cameras: the cameras file's offsets;
  // without: estimated by the self-calibration), "none", or a FILE as for
  // calibrate (pipeline/calibrate.h ResolveSync).
  std::string sync = kDefaultSync;
  RigTriangulationOptions triangulation;  // DLT / refinement / view RANSAC settings
  bool per_frame = false;                 // moving cameras: estimate the rig in every frame (default method;
                                          // no --cameras; only camera 0's pose3d_cam is written)
  bool write_camera_frames = true;        // also write <camera>.pose3d_cam.npy
  PeopleMatchingOptions people;           // a capture with every person (version 2), matched with the rig
  bool progress = true;                   // progress lines on stderr
  bool strict = false;                    // any warning is an Error, after the outputs are written
  int shard_index = 0;                    // this process's shard of the sequences, [0, shard_count)
  int shard_count = 1;                    // > 1: triangulate only this shard's sequences (needs cameras_path or
                                          // per_frame, and out_dir)
  void Check() const;                     // throws Error on a bad value
};

struct TriangulatedSequence {
  std::string name;             // the capture's sequence
  int person = -1;              // -1: the capture's main-person keypoints; k: person k (version 2)
  JointArray pose3d_world;      // (F,17,3) metres, NaN where missing
  JointArray quality_px;        // (F,17,1) reprojection px, NaN where missing
  JointArray views_used;        // (F,17,1) number of views used, 0 where missing
  RigTriangulationStats stats;  // coverage, histogram, reprojection stats
};

struct TriangulateResult {
  std::vector<Camera> cameras;                  // the rig used (calibrated or read), world = camera 0
  std::vector<TriangulatedSequence> sequences;  // in capture order
  Json report;                                  // the content of triangulation.json
  bool calibrated = false;                      // true when the rig was self-calibrated here
  // What the run cannot vouch for (also in triangulation.json "warnings" and
  // on stderr); the self-calibration's own, when it ran here, come first,
  // prefixed "calibration: ".
  std::vector<std::string> warnings;
};

// With shard_count > 1, result.sequences and result.report hold this
// shard's sequences only; result.report["merged"] says whether this call
// also wrote the merged triangulation.json.
TriangulateResult RunTriangulateImpl(const TriangulateOptions& options);

// The shard of every sequence: longest first to the least-loaded shard
// (ties: the lower index), so the shards' frame totals are balanced; it
// depends only on the frame counts, so every process computes the same.
std::vector<int> AssignShards(const std::vector<int64_t>& frames, int count);

// The name of shard i's report: "triangulation.shard-<i>-of-<N>.json".
std::string ShardReportName(int index, int count);

// Writes out_dir/triangulation.json from the N shard reports when all are
// present and belong to the same run (same capture, rig, method and
// settings); returns false (writing nothing) otherwise.
bool MergeTriangulationShards(const std::string& out_dir, int count);

}  // namespace tripose
