// `tripose session DIR`: a Pose2Sim-like project folder from the detections
// to a TRC (and C3D) per trial and person, in one command:
//   1. import every trial (a folder under DIR holding `pose/` with one
//      `<camera>_json` OpenPose folder per camera; `--pose-folder` picks
//      another name, e.g. pose-associated) as one sequence each of one
//      capture (OUT/capture), with the calibration TOML's intrinsics (the
//      first Calib*.toml in a folder whose name contains "calib" directly
//      under DIR, or --calib);
//   2. calibrate once from every trial pooled (OUT/cameras.json);
//   3. triangulate every trial and person (OUT/triangulation);
//   4. per trial and person: filter (Butterworth, gap filling) and export
//      OUT/<trial>/<trial>.trc and .c3d (person k > 0: <trial>_p<k>.*), and
//      the cameras as OUT/Calib_tripose.toml. The main person's TRC/C3D
//      hold the detector's every keypoint with Pose2Sim's marker names
//      (heels, toes...: what OpenSim's IK setups read) when the import kept
//      them, and the H36M-17 joints go to <trial>_h36m.*;
//   5. a summary table (printed and OUT/session.json): per trial frames,
//      people, coverage, files; the calibration's reprojection and, when
//      the TOML had extrinsics, the rotations against them.
// Resumable: a step runs only when its output is missing or older than its
// input (the capture, cameras.json, triangulation.json), so a run that was
// stopped picks up where it was; --force redoes every step. A trial folder
// that appears later is imported and everything after it redone.
//
// The world (--world, calib/world_frame.h) is gravity-aligned by default:
// +Z up, the floor at Z = 0, from the shanks of a trial whose name contains
// "static" (Pose2Sim's static trial), else from the pelvis over the
// supporting foot. cameras.json, Calib_tripose.toml, triangulation/ and the
// TRC/C3D all share it, so the TRC reprojects through the TOML. The floor is
// the still ankles less an ankle height (0.12 of the leg, from CMU mocap) (the H36M-17 joints
// have no heel or toe); a vertical estimated from motion, and --world
// camera0 (TRC/C3D levelled from posture, the floor not at 0), are said in a
// warning (stderr and session.json).
#pragma once

#include <string>
#include <vector>

#include "tripose/core/filtering.h"
#include "tripose/core/json.h"

namespace tripose {

struct SessionOptions {
  std::string dir;                   // the project folder
  std::string out;                   // output folder (not inside a trial)
  std::string calib;                 // calibration TOML; empty: found under dir
  std::string pose_folder = "pose";  // each trial's folder of <camera>_json folders
  double fps = 0;                    // 0: as import (Pose2Sim Config.toml frame_rate, else 30)
  PoseFilterOptions filter;          // filter.fps ignored (the capture's); cutoff 0: no low-pass
  std::string world = "auto";        // the world of every output (ParseWorldSpec)
  double ankle_height_m = 0;         // > 0: ankle keypoint above the floor, m (else 0.12 of the leg)
  bool force = false;                // redo every step
  int threads = 2;
  bool progress = true;
  // Trials with videos and no detections: `tripose detect` runs on them
  // first (MoveNet, in the LibTorch program tripose-learn).
  std::string detect_model = "thunder";  // lightning | thunder | multipose
  std::string detect_program;            // empty: tripose-learn beside the running program
  void Check() const;
};

struct SessionTrial {
  std::string name;   // the sequence name (the trial folder's name)
  std::string folder;
  std::vector<std::string> camera_folders;  // <pose_folder>/<camera>_json
  // A trial with no detections but a videos/ folder: its videos (one per
  // camera, sorted; camera names are the file stems), detected by the session.
  std::vector<std::string> videos;
};

struct SessionResult {
  std::vector<SessionTrial> trials;
  std::vector<std::string> steps_run, steps_skipped;
  std::vector<std::string> warnings;  // printed, and in session.json
  Json summary;       // OUT/session.json
  std::string table;  // the printed table
};

// The trials under `dir`: folders (depth <= 3) with a `pose_folder` holding
// one or more *_json folders, or else a videos/ folder holding videos (.mp4,
// .avi, .mov, .mkv; Pose2Sim's layout before pose estimation), sorted by
// path. Throws when none is found or two trials share a name.
std::vector<SessionTrial> FindSessionTrials(const std::string& dir, const std::string& pose_folder);

SessionResult RunSessionImpl(const SessionOptions& options);

}  // namespace tripose
