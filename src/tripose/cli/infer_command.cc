// `tripose infer` (pipeline/infer.h). Built only with LibTorch.
#ifdef TRIPOSE_HAVE_TORCH

#include <iostream>

#include "tripose/core/fs.h"
#include "tripose/core/split.h"
#include "tripose/cli/command.h"
#include "tripose/cli/commands.h"
#include "tripose/pipeline/infer.h"

namespace tripose {

int RunInferCommand(int argc, char** argv) {
  CLI::App app{
      "Lift one camera's 2D keypoints to 3D with a trained model, whole sequences (edge padded): "
      "writes PRED_DIR/<seq>.npy, float32 (F,17,3), root-relative metres in the camera frame. The 2D comes "
      "from a capture (--capture, or --input CAPTURE), or straight from one camera's detector output "
      "(--input OPENPOSE_DIR or an AlphaPose / COCO results JSON), imported into PRED_DIR/capture first "
      "as `tripose import` would.",
      "infer"};
  InferOptions o;
  std::string seqs, image_size;
  bool quiet = false;
  app.add_option("--model", o.model_dir,
                 "MODEL_DIR written by `tripose train`, or a model file from `tripose pack-model` (default: the "
                 "shipped lifter, models/lifter/default.pt; see docs/training.md for what it was trained on)");
  app.add_option("--checkpoint", o.checkpoint, "best (falls back to last) | last | a checkpoint path")
      ->capture_default_str();
  app.add_option("--capture", o.capture, "capture directory (capture.json); or give --input");
  app.add_option("--input", o.input,
                 "a capture directory, an OpenPose folder of per-frame JSON (BODY_25 / BODY_25B), or an AlphaPose "
                 "(COCO-17 / HALPE-26) or COCO keypoint results JSON, of one camera");
  app.add_option("--input-format", o.input_format,
                 "auto | capture | openpose | alphapose | coco; auto: a folder with capture.json is a capture, "
                 "another folder OpenPose, a file AlphaPose when its entries have \"box\" or \"idx\", else COCO")
      ->capture_default_str();
  app.add_option("--image-size", image_size,
                 "WxH in pixels of detector --input (the 2D is normalised by the image width); or give --calib");
  app.add_option("--calib", o.calib,
                 "Pose2Sim/anipose calibration TOML: the image size of detector --input, from its camera --camera "
                 "(or its only camera)");
  app.add_option("--sequence", o.sequence,
                 "sequence name of detector --input, and so of PRED_DIR/<seq>.npy (default: the folder holding it)");
  app.add_option("--camera", o.camera,
                 "camera to lift (the output is in its frame); may be left out when the capture has one camera; "
                 "for detector --input it names the imported camera (default: from the input's folder)");
  app.add_option("--seqs", seqs, "comma-separated sequences of a capture (default: every sequence seen by --camera)");
  app.add_option("--out", o.out_dir, "PRED_DIR")->required();
  app.add_option("--batch", o.batch, "windows per forward pass")->capture_default_str();
  app.add_option("--threads", o.threads, "CPU threads (0: LibTorch's default)")->capture_default_str();
  app.add_option("--device", o.device, "cpu | cuda (needs a CUDA LibTorch)")->capture_default_str();
  app.add_flag("--stream", o.stream,
               "lift frame by frame with the streaming lifter, as a live feed would (a model trained with --causal "
               "and --input-norm frame or width; CPU): the same poses, and the cost per frame in the summary");
  app.add_option("--flip-test", o.flip_test,
                 "auto | on | off: also lift every window mirrored (x -> -x, left and right joints exchanged), "
                 "mirror that prediction back and average the two (test-time flip augmentation; twice the cost); "
                 "auto: on for a model trained with mirror augmentation (--flip-prob > 0), off for one trained without "
                 "(on warns for it) and with --stream, which lifts each frame once")
      ->capture_default_str();
  app.add_flag("--quiet", quiet, "no progress or summary on stderr");
  return RunCommand(app, argc, argv, [&] {
    o.seqs = SplitComma(seqs);
    ParseImageSizeFlag(image_size, "infer", &o.image_width, &o.image_height);
    o.progress = !quiet;
    o.config_toml = ResolvedConfig(app);
    const InferResult r = RunInferImpl(o);
    if (!quiet) std::cerr << "infer: " << r.BriefReport() << "\n";
    for (const std::string& w : r.warnings) std::cerr << "infer: warning: " << w << "\n";  // also with --quiet
  });
}

}  // namespace tripose

#endif  // TRIPOSE_HAVE_TORCH
