// `tripose infer` (pipeline/infer.h). Built only with LibTorch.
#ifdef TRIPOSE_HAVE_TORCH

#include <iostream>

#include "tripose/core/fs.h"
#include "tripose/core/split.h"
#include "tripose/pipeline/command.h"
#include "tripose/pipeline/infer.h"

namespace tripose {

int RunInferCommand(int argc, char** argv) {
  CLI::App app{"Lift one camera's 2D keypoints to 3D with a trained model, whole sequences (edge padded): "
               "writes PRED_DIR/<seq>.npy, float32 (F,17,3), root-relative metres in the camera frame.",
               "infer"};
  InferOptions o;
  std::string seqs;
  bool quiet = false;
  app.add_option("--model", o.model_dir, "MODEL_DIR written by `tripose train`")->required();
  app.add_option("--checkpoint", o.checkpoint, "best (falls back to last) | last | a checkpoint path")
      ->capture_default_str();
  app.add_option("--capture", o.capture, "capture directory (capture.json)")->required();
  app.add_option("--camera", o.camera, "camera to lift (the output is in its frame)")->required();
  app.add_option("--seqs", seqs, "comma-separated sequences (default: every sequence seen by --camera)");
  app.add_option("--out", o.out_dir, "PRED_DIR")->required();
  app.add_option("--batch", o.batch, "windows per forward pass")->capture_default_str();
  app.add_option("--threads", o.threads, "CPU threads (0: LibTorch's default)")->capture_default_str();
  app.add_option("--device", o.device, "cpu | cuda (needs a CUDA LibTorch)")->capture_default_str();
  app.add_flag("--quiet", quiet, "no progress or summary on stderr");
  return RunCommand(app, argc, argv, [&] {
    o.seqs = SplitComma(seqs);
    o.progress = !quiet;
    const InferResult r = RunInferImpl(o);
    WriteFileAtomic(JoinPath(o.out_dir, "infer_config.toml"), ResolvedConfig(app));
    if (!quiet) std::cerr << "infer: " << r.BriefReport() << "\n";
  });
}

TRIPOSE_REGISTER_COMMAND(infer, "lift a camera's 2D keypoints to root-relative 3D with a trained model", RunInferCommand);

}  // namespace tripose

#endif  // TRIPOSE_HAVE_TORCH
