// `tripose infer`: runs a trained lifter over whole sequences of one camera.
//
//   tripose infer --model MODEL_DIR --capture CAPTURE --camera NAME [--seqs d,e]
//                 --out PRED_DIR [--batch B] [--threads T] [--device cpu|cuda]
//   tripose infer --model MODEL_DIR --input INPUT [--camera NAME] --out PRED_DIR
//                 [--input-format auto|capture|openpose|alphapose|coco]
//                 [--image-size WxH | --calib TOML] [--sequence NAME]
//
// INPUT is a capture directory (as --capture), or one camera's detector
// output: an OpenPose folder of per-frame JSON, or an AlphaPose / COCO
// results JSON. Detector output is first imported (pipeline/import.h, the
// same mapping to H36M-17 and main-person choice as `tripose import`) into
// PRED_DIR/capture, which is kept, so that `tripose render` or a second
// `infer --capture` can use it. Its image size (the 2D is normalised by the
// image width) comes from --image-size, or from the camera NAME (or the only
// camera) of a Pose2Sim/anipose --calib TOML.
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
  std::string model_dir;              // MODEL_DIR from `tripose train`, or a packed model file; empty: the default lifter
  // Frame by frame through the streaming lifter (learn/streaming.h; a model
  // trained with --causal and --input-norm frame or width, CPU): what a live
  // feed costs per frame, the same poses as the offline path.
  bool stream = false;
  // Test-time flip augmentation (learn/trainer.h LiftOptions::flip_test):
  // auto | on | off; auto is on for the offline path of a model trained with
  // mirror augmentation (flip_prob > 0), off otherwise (a model that never saw
  // mirror images may lift them badly: `on` for such a model is done, with a
  // warning) and off with `stream` (on with `stream` is refused: the
  // streaming lifter lifts each frame once).
  std::string flip_test = "auto";
  std::string checkpoint = "best";    // best (falls back to last) | last | a checkpoint path
  std::string capture;                // CAPTURE directory (or give `input`)
  std::string input;                  // a capture directory or one camera's detector output
  std::string input_format = "auto";  // auto | capture | openpose | alphapose | coco
  int image_width = 0;                // px, for detector input without `calib`
  int image_height = 0;
  std::string calib;              // Pose2Sim/anipose TOML giving a detector input's image size
  std::string sequence;           // sequence name of a detector input (default: from its folder)
  std::string camera;             // camera whose 2D is lifted (its frame is the output's); may be
                                  // empty when the capture has one camera, or for detector input
  std::vector<std::string> seqs;  // sequences; empty: every sequence with keypoints of `camera`
  std::string out_dir;            // PRED_DIR
  std::string config_toml;        // written as out_dir/infer_config.toml with the predictions (empty: none)
  int64_t batch = 1024;           // windows per forward pass
  int threads = 0;                // CPU threads (0: LibTorch's default)
  std::string device = "cpu";     // cpu | cuda
  bool progress = true;           // progress lines on stderr
  void Check() const;
};

struct InferSequenceResult {
  std::string name;
  int64_t frames = 0;
  int64_t frames_without_2d = 0;  // written as NaN
  std::string path;               // PRED_DIR/<seq>.npy
};

struct InferResult {
  std::string capture;  // the capture that was read (PRED_DIR/capture for detector input)
  std::string camera;   // the camera that was lifted
  std::vector<InferSequenceResult> sequences;
  int64_t frames = 0;
  double seconds = 0;  // wall time of the forward passes
  double frames_per_s = 0;
  bool stream = false;       // lifted frame by frame (InferOptions::stream)
  bool flip_test = false;    // each window also lifted mirrored, the two averaged
  std::vector<std::string> warnings;  // printed and written to prediction.json
  double max_ms_per_frame = 0;  // stream: the slowest frame
  Json ToJson() const;
  std::string BriefReport() const;
};

InferResult RunInferImpl(const InferOptions& options);

}  // namespace tripose

#endif  // TRIPOSE_HAVE_TORCH
