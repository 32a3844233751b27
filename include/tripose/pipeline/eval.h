// `tripose eval`: scores predicted 3D poses (and optionally a calibrated rig)
// against a capture's ground truth. One of the few commands that reads
// ground_truth.
#pragma once

#include <string>
#include <vector>

#include "tripose/core/json.h"
#include "tripose/geometry/metrics.h"

namespace tripose {

struct EvalOptions {
  std::string pred;               // PRED_DIR (<seq>.npy) or TRIANG_DIR (<seq>/pose3d_world.npy)
  std::string gt;                 // capture directory with a ground_truth block
  std::string camera;             // frame of <seq>.npy predictions; empty: read PRED_DIR/prediction.json, else camera 0
  std::string cameras;            // optional CAMERAS.json to score relative rotations against the truth
  std::vector<std::string> seqs;  // restrict to these sequences (empty: every one found)
  std::string json_out;           // write the table as JSON here (optional)
  bool quiet = false;             // do not print the table
  void Check() const;
};

struct EvalSequenceResult {
  std::string name;
  std::string source;  // file scored
  std::string frame;   // the frame both poses were compared in
  PoseErrorSummary errors;
  int64_t frames_total = 0;
  double coverage = 0;  // fraction of frames with a complete predicted pose
};

struct EvalResult {
  std::vector<EvalSequenceResult> sequences;
  PoseErrorSummary overall;  // frame-weighted over sequences
  double coverage = 0;
  // Relative-rotation errors (degrees) of every camera pair, when --cameras is given.
  std::vector<double> pair_rotation_error_deg;
  double rotation_error_median_deg = -1, rotation_error_max_deg = -1;
  Json ToJson() const;
  std::string Table() const;
};

EvalResult RunEvalImpl(const EvalOptions& options);

}  // namespace tripose
