// `tripose infer`: runs a trained lifter over whole sequences of one camera.
//
//   tripose infer --model MODEL_DIR --capture CAPTURE --camera NAME [--seqs d,e]
//                 --out PRED_DIR [--batch B] [--threads T] [--device cpu|cuda]
//
// Single view: every frame f of a sequence gets the window f-h..f+h of the
// camera's 2D keypoints (edge padded at the sequence ends, normalised by the
// image width as in training), lifted in batches. Outputs, atomically:
//   PRED_DIR/<seq>.npy       float32 (F,17,3), root-relative metres in the
//                            camera's frame; frames whose centre frame has no
//                            2D joint at all are NaN (nothing to lift)
//   PRED_DIR/prediction.json {"format":"tripose-prediction","camera":NAME,
//                            "model":..., "checkpoint":..., "sequences":[...]}
//                            (`tripose eval` reads "camera" from it)
#pragma once

#ifdef TRIPOSE_HAVE_TORCH

#include <string>
#include <vector>

#include "tripose/core/json.h"

namespace tripose {

struct InferOptions {
  std::string model_dir;              // MODEL_DIR from `tripose train`
  std::string checkpoint = "best";    // best (falls back to last) | last | a checkpoint path
  std::string capture;                // CAPTURE directory
  std::string camera;                 // camera whose 2D is lifted (its frame is the output's)
  std::vector<std::string> seqs;      // sequences; empty: every sequence with keypoints of `camera`
  std::string out_dir;                // PRED_DIR
  int64_t batch = 1024;               // windows per forward pass
  int threads = 0;                    // CPU threads (0: LibTorch's default)
  std::string device = "cpu";         // cpu | cuda
  bool progress = true;               // progress lines on stderr
  void Check() const;
};

struct InferSequenceResult {
  std::string name;
  int64_t frames = 0;
  int64_t frames_without_2d = 0;      // written as NaN
  std::string path;                   // PRED_DIR/<seq>.npy
};

struct InferResult {
  std::vector<InferSequenceResult> sequences;
  int64_t frames = 0;
  double seconds = 0;                 // wall time of the forward passes
  double frames_per_s = 0;
  Json ToJson() const;
  std::string BriefReport() const;
};

InferResult RunInferImpl(const InferOptions& options);

// The command itself (argv[0] = "infer"): parses the flags and runs RunInferImpl.
int RunInferCommand(int argc, char** argv);

}  // namespace tripose

#endif  // TRIPOSE_HAVE_TORCH
