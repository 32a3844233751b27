// `tripose detect VIDEO... --out CAPTURE`: the cameras' videos to a capture
// with the built-in 2D detector (MoveNet on the TensorFlow.js loader,
// detect/movenet.h), with no other tool (docs/detect.md).
//
// - One video per camera; camera names from the file names (their stems)
//   or --cameras. Decoded with OpenCV's VideoCapture; a frame that fails to
//   decode is counted and skipped (after 30 failures in a row the video is
//   taken to end there), never fatal.
// - The raw detections (COCO-17 results, every person the model gives, in
//   the frame's pixels) go to a detections folder, default CAPTURE.detections,
//   in chunks of `chunk_frames` frames per camera (<cam>/<first>-<last>.json,
//   each written whole). A rerun with the same model and settings reuses the
//   chunks that exist, so a killed run resumes where it stopped; each chunk
//   starts from the whole frame, so resumed and uninterrupted runs write the
//   same detections. --frames A:B detects a range only.
// - Then the per-camera results (<cam>.json) are imported as `tripose import
//   coco` would (every person tracked, capture version 2, or the main person
//   with --main-only), with the intrinsics of --calib, or --focal / --fov and
//   the videos' size, and the videos' frame rate. The detection summary goes
//   to DETECTIONS/detect.json and CAPTURE/detect.json.
#pragma once

#include <string>
#include <vector>

#include "tripose/core/json.h"
#include "tripose/detect/movenet.h"
#include "tripose/pipeline/import.h"

namespace tripose {

struct DetectOptions {
  std::vector<std::string> videos;        // one per camera
  std::string out;                        // capture folder
  std::string detections;                 // empty: out + ".detections"
  std::vector<std::string> camera_names;  // empty: the videos' file stems
  MoveNetOptions model;
  int threads = 0;                        // 0: all cores; cameras run in parallel, the rest go to LibTorch
  int64_t first_frame = 0;                // frames [first_frame, last_frame] of every video
  int64_t last_frame = -1;                // -1: to the end
  int chunk_frames = 500;                 // frames per detections chunk
  bool import = true;                     // false: the detections only
  ImportOptions import_options;           // detector/inputs/out/format/fps are set here
  bool progress = false;

  void Check() const;
};

struct DetectCameraSummary {
  std::string name;
  std::string video;
  int width = 0, height = 0;
  double fps = 0;
  int64_t frames_in_video = 0;   // as the container says (0: unknown)
  int64_t frames_detected = 0;   // frames run through the model by this run
  int64_t frames_reused = 0;     // frames whose chunk an earlier run wrote
  int64_t frames_failed = 0;     // frames that failed to decode
  int64_t frames_with_person = 0;  // of the frames in range: a person with mean confidence >= 0.3
  double mean_confidence = 0;    // mean keypoint confidence of the best person, over frames with one
  double seconds = 0;            // decode + detect, this run
};

struct DetectSummary {
  std::string model;       // kind
  std::string model_path;
  std::string detections_dir;
  std::vector<DetectCameraSummary> cameras;
  double seconds = 0;
  double frames_per_second = 0;  // frames detected (all cameras) per second of wall time
  bool imported = false;
  ImportSummary import_summary;
  std::vector<std::string> warnings;

  std::string BriefReport() const;
  Json ToJson() const;
};

DetectSummary RunDetectImpl(const DetectOptions& options);

}  // namespace tripose
