// `tripose import openpose|alphapose|coco INPUT... --out CAPTURE`: real
// detector output into a capture (docs/import.md).
//
// - openpose: one folder of per-frame JSON per camera (BODY_25 / BODY_25B);
//   alphapose: one results JSON per camera (COCO-17 / HALPE-26);
//   coco: one COCO-style keypoint results JSON per camera (COCO-17).
// - Intrinsics from a Pose2Sim/anipose TOML (--calib; cameras matched to the
//   inputs in order), else K from --image-size and --focal, or --fov (the
//   horizontal field of view), principal point at the image centre.
// - Frames keep their numbers across cameras: row r of every camera is frame
//   number (first + r), first/last being the smallest/largest frame number of
//   any camera; rows a camera lacks are missing (NaN, NaN, 0), with a warning.
// - The capture has no ground_truth block (a board calibration is not ground
//   truth). With --calib the TOML's extrinsics are written beside it as
//   CAPTURE/reference_cameras.json (tripose-cameras format), for comparing a
//   self-calibration against the board. CAPTURE/import.json records the
//   inputs and the per-camera figures.
#pragma once

#include <string>
#include <vector>

#include "tripose/core/json.h"
#include "tripose/io/detections.h"
#include "tripose/io/people_tracking.h"

namespace tripose {

constexpr double kImportDefaultFps = 30.0;     // when --fps is 0 and no Pose2Sim Config.toml gives frame_rate
constexpr double kImportDefaultFovDeg = 60.0;  // horizontal FoV assumed without --calib, --focal or --fov
// MoveNet's keypoint confidences at or below this are missing when `tripose
// detect` (or a session's detection) imports them (MoveNet's own display
// threshold).
constexpr float kMoveNetMinConfidence = 0.3f;

struct ImportOptions {
  std::string detector;                // openpose | alphapose | coco
  std::vector<std::string> inputs;     // one per camera: a folder (openpose) or a results file
  std::string out;                     // capture directory
  std::string config_toml;             // written as out/import_config.toml with the capture (empty: none)
  std::string calib;                   // Pose2Sim/anipose calibration TOML; empty: none
  double calib_metres_per_unit = 1.0;  // metres per TOML translation unit (anipose in mm: 0.001)
  std::string format = "auto";  // openpose: auto|body25|body25b; alphapose: auto|coco17|halpe26; coco: auto|coco17
  double fps = 0.0;             // frames per second; 0: Pose2Sim Config.toml frame_rate, else 30
  std::string sequence;         // sequence name; empty: from the input folders
  std::vector<std::string> camera_names;  // empty: the TOML's names, else from the inputs
  int image_width = 0;                    // px; required without --calib
  int image_height = 0;                   // px; required without --calib
  double focal_px = 0.0;                  // px, fx = fy; without --calib (0: from the FoV)
  double fov_deg = 0.0;                   // degrees, horizontal; without --calib (0: 60 unless --focal)
  PersonSelectOptions select;             // main-person choice
  // Every person (capture version 2): each camera's detections tracked over
  // time (io/people_tracking.h); tracking.min_confidence is select's.
  bool people = true;                     // false (--main-only): version 1, the main person only
  TrackingOptions tracking;
  bool progress = false;                  // a progress bar per camera on stderr while its files are read
  // An existing capture in `out`: append = add this import as one more
  // sequence (a session of several trials; the cameras must match by name,
  // image size and intrinsics, the fps too); replace = overwrite it; neither:
  // an error, so that a second import never replaces a trial without a word.
  bool append = false;
  bool replace = false;

  void Check() const;
};

struct ImportCameraSummary {
  std::string name;
  std::string source;
  std::string format;       // detector skeleton that was read
  int64_t rows_read = 0;    // frames the input has (files / image ids)
  int64_t first_frame = 0;  // frame numbers in the input
  int64_t last_frame = 0;
  TrackStats stats;           // over the rows read
  double inside_image = 0.0;  // fraction of present joints inside [0,W)x[0,H)
  TrackingStats tracking;     // every person (options.people)
  // Rows where the main pick is another track than in the previous row
  // where both had a pick: the main person changed identity.
  int64_t main_track_changes = 0;
};

struct ImportSummary {
  std::string capture_dir;
  std::string sequence;
  int64_t frames = 0;       // rows of the capture's sequence
  int64_t first_frame = 0;  // frame number of row 0
  double fps = 0.0;
  std::string fps_source;         // "--fps", a Config.toml path, or "default"
  std::string intrinsics_source;  // the TOML path, or "--focal ...", "--fov ..."
  bool wrote_reference_cameras = false;
  int appended_to = -1;  // --append: the sequences the capture had before; -1: a new capture
  std::vector<ImportCameraSummary> cameras;
  std::vector<std::string> warnings;

  std::string BriefReport() const;
  Json ToJson() const;
};

ImportSummary RunImportImpl(const ImportOptions& options);

// The CLI entry point (pipeline/import_command.cc), exposed for tests.
int RunImport(int argc, char** argv);

// Focal length in px of a pinhole with this horizontal field of view.
double FocalFromHorizontalFov(int image_width, double fov_deg);

// frame_rate of the nearest Pose2Sim Config.toml at or above `dir` (at most
// `levels` folders up, the deepest that sets a numeric [project] frame_rate
// wins, as Pose2Sim merges trial > participant > session). Returns 0 when
// none; `source` receives the file.
double FindPose2SimFrameRate(const std::string& dir, int levels, std::string* source);

}  // namespace tripose
