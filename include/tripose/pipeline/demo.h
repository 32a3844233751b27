// `tripose demo`: the whole method on built-in data, no files needed.
//   1. synth: procedural motions (walk, jog, jump, turn, squat, wave, and a
//      held-out mixed take) filmed by a virtual 4-camera ring with pixel
//      noise, outliers and dropouts;
//   2. calibrate: self-calibration from the 2D keypoints alone (rotation
//      error against the virtual rig);
//   3. triangulate (P-MPJPE against the ground truth);
//   4. train a small GRUA lifter in `mv` mode (L_T + L_R, no 3D labels),
//      within a wall-clock budget (--train-minutes);
//   5. infer on the held-out take from one camera, with the last checkpoint
//      (the per-epoch validation on the held-out take is shown, never used
//      to pick a checkpoint);
//   6. eval: the lifter's MPJPE, N-MPJPE and P-MPJPE.
// Every step prints its figures; demo_summary.json collects them.
#pragma once

#include <string>

#include "tripose/core/json.h"

namespace tripose {

struct DemoOptions {
  std::string out_dir = "demo_out";  // where every output goes
  bool quick = false;                // CI smoke test: short takes, a tiny model, 1 epoch
  int threads = 2;                   // CPU threads for calibration and training
  uint64_t seed = 1;                 // motions, noise and training
  double noise_px = 2.0;             // 2D noise sigma (px)
  double outliers = 0.01;            // share of outlier detections
  int64_t hidden = 128;              // lifter width (GRU and FC); quick: 32
  int64_t epochs = 8;                // training epochs at most; quick: 1
  int64_t steps_per_epoch = 150;     // optimiser steps per epoch (batch 128); quick: 30
  double train_minutes =
      4.0;  // wall-clock budget of step 4: training stops (with a checkpoint) when it is spent; quick: 1
  double take_seconds = 16;  // length of each training take (s); quick: 4
  bool train = true;         // steps 4-6 (needs the LibTorch build)
  void Check() const;
};

// Runs the demo; returns the summary written to OUT/demo_summary.json.
Json RunDemoImpl(const DemoOptions& options);

}  // namespace tripose
