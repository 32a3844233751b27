// `tripose pack-model` (learn/trainer.h PackLifter). Built only with LibTorch.
#ifdef TRIPOSE_HAVE_TORCH

#include <iostream>

#include "tripose/cli/command.h"
#include "tripose/cli/commands.h"
#include "tripose/learn/trainer.h"

namespace tripose {

int RunPackModelCommand(int argc, char** argv) {
  CLI::App app{
      "Pack a trained lifter for inference: the weights and the options of one checkpoint of MODEL_DIR, without "
      "the optimiser state (about a third of a checkpoint's size), into one file that `tripose infer --model "
      "FILE` reads. A packed model cannot be resumed.",
      "pack-model"};
  std::string model_dir, which = "best", out, note;
  app.add_option("MODEL_DIR", model_dir, "the output folder of `tripose train`")->required();
  app.add_option("--checkpoint", which, "best (falls back to last) | last | a checkpoint path")
      ->capture_default_str();
  app.add_option("--out", out, "the model file to write (e.g. models/lifter/default.pt)")->required();
  app.add_option("--note", note, "a line stored in the file (what the model was trained on)");
  return RunCommand(app, argc, argv, [&] {
    const int64_t bytes = PackLifter(model_dir, which, out, note);
    std::cerr << "pack-model: " << out << " (" << bytes << " bytes)\n";
  });
}

}  // namespace tripose

#endif  // TRIPOSE_HAVE_TORCH
