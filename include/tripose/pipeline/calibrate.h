// `tripose calibrate CAPTURE --out CAMERAS.json [--method paper|default]`:
// self-calibrates a rig from the capture's 2D keypoints, confidences and
// intrinsics (never its ground truth) and writes a tripose-cameras file
// (io/cameras_file.h) whose translations are in metres (scale from the
// bone-length prior). Its world is camera 0's frame, or with --world a
// gravity-aligned one with the floor at Z = 0 (calib/world_frame.h: the
// calibration sequences are triangulated with the new rig and the vertical
// and floor measured on them; the cameras file says which in "world" and
// summary.world). The method itself lives in calib/self_calibration.h; this
// is the file-level job around it.
#pragma once

#include <string>

#include "tripose/calib/people_matching.h"
#include "tripose/calib/self_calibration.h"
#include "tripose/calib/world_frame.h"
#include "tripose/io/cameras_file.h"
#include "tripose/io/capture.h"

namespace tripose {

// The --sync default of calibrate and triangulate.
constexpr const char* kDefaultSync = "auto";

struct CalibrateOptions {
  std::string capture_dir;       // capture directory (capture.json)
  std::string out_path;          // CAMERAS.json to write; empty: do not write
  SelfCalibrationOptions calib;  // method, pooling, RANSAC, BA, scale, threads
  // Time offsets between the cameras: "auto" (estimated from the keypoints),
  // "none" (in sync), or a JSON file {"camera name": frames, ...} or a
  // cameras file (its cameras' time_offset_frames). Sets calib.sync_mode.
  std::string sync = kDefaultSync;
  bool progress = true;          // progress lines on stderr for long jobs
  // Warnings (SelfCalibrationResult::warnings) are always printed on stderr
  // and written in CAMERAS.json's summary; strict: then an Error (after the
  // file is written), so that scripts stop on a rig the tool cannot vouch for.
  bool strict = false;
  PeopleMatchingOptions people;  // a capture with every person (version 2)
  // The world of the cameras file: camera0 | auto | static[:TRIAL] | motion
  // | up:X,Y,Z (ParseWorldSpec).
  std::string world = "camera0";
  double ankle_height_m = 0;  // > 0: the ankle keypoint's height above the floor (WorldFrameOptions)
  void Check() const;  // throws Error on a bad value
};

// A capture with every person (version 2): the calibration's input is every
// person seen by two or more cameras, matched across the cameras before
// calibration (calib/people_matching.h), one sequence "<seq>.p<k>" each.
struct CalibrationPeople {
  bool used = false;                             // the capture has people
  std::vector<std::string> sequences;            // capture sequence of each matching
  std::vector<PeopleMatchingResult> matchings;   // per sequence with people
  std::vector<std::string> warnings;             // e.g. a camera whose main pick is someone else
  Json ToJson(const std::vector<Camera>& cameras) const;
};
struct CalibrateResult {
  RigFile rig;                  // cameras with extrinsics, scale source and summary
  SelfCalibrationResult calib;  // the full numerical outcome
  CalibrationPeople people;     // a version 2 capture: who is who across cameras
  WorldFrame world;             // rig.cameras are calib.cameras moved into it
};

// Loads every sequence's keypoints of `capture` into the calibration layer's
// input (one JointArray per camera and sequence, in capture order). The
// files are read on `threads` threads; a failure throws the error of the
// first failing file in capture order.
std::vector<MultiViewSequence> LoadMultiViewSequences(const Capture& capture, int threads = 1);

// `threads` reads the keypoint files of a capture without people (as
// LoadMultiViewSequences); the people path reads them in order.
std::vector<MultiViewSequence> LoadCalibrationSequences(const Capture& capture, const PeopleMatchingOptions& options,
                                                        CalibrationPeople* people, int threads = 1);

// Resolves a --sync value for `capture` into calib's sync settings (mode,
// given offsets in capture camera order, the capture's fps). A file that
// names an unknown camera, misses one, or holds a non-number is an Error.
void ResolveSync(const std::string& sync, const Capture& capture, SelfCalibrationOptions* calib);

// The rig file for a calibration result (summary included).
RigFile RigFileFromCalibration(const SelfCalibrationResult& result);

// Reads the capture, calibrates, writes out_path (atomically) when set, and
// prints a one-paragraph report to stderr when options.progress.
CalibrateResult RunCalibrateImpl(const CalibrateOptions& options);

}  // namespace tripose
