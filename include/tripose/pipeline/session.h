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
//      the cameras as OUT/Calib_tripose.toml;
//   5. a summary table (printed and OUT/session.json): per trial frames,
//      people, coverage, files; the calibration's reprojection and, when
//      the TOML had extrinsics, the rotations against them.
// Resumable: a step runs only when its output is missing or older than its
// input (the capture, cameras.json, triangulation.json), so a run that was
// stopped picks up where it was; --force redoes every step. A trial folder
// that appears later is imported and everything after it redone.
//
// The world is the self-calibrated one (camera 0's frame); the TRC/C3D are
// levelled from the person's posture (--up auto, io/export.h), as the
// walkthrough does. That vertical can be tens of degrees off for a person
// who leans (21 deg on the Pose2Sim balancing trial): every run says so in
// a warning (stderr and session.json), since the files look right.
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
  bool force = false;                // redo every step
  int threads = 2;
  bool progress = true;
  void Check() const;
};

struct SessionTrial {
  std::string name;   // the sequence name (the trial folder's name)
  std::string folder;
  std::vector<std::string> camera_folders;
};

struct SessionResult {
  std::vector<SessionTrial> trials;
  std::vector<std::string> steps_run, steps_skipped;
  std::vector<std::string> warnings;  // printed, and in session.json
  Json summary;       // OUT/session.json
  std::string table;  // the printed table
};

// The trials under `dir`: folders (depth <= 3) with a `pose_folder` holding
// one or more *_json folders, sorted by path. Throws when none is found or
// two trials share a name.
std::vector<SessionTrial> FindSessionTrials(const std::string& dir, const std::string& pose_folder);

SessionResult RunSessionImpl(const SessionOptions& options);

}  // namespace tripose
