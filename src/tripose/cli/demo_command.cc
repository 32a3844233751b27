#include "tripose/core/fs.h"
#include "tripose/cli/command.h"
#include "tripose/cli/commands.h"
#include "tripose/pipeline/demo.h"

namespace tripose {
namespace {

int RunDemo(int argc, char** argv) {
  CLI::App app{
      "Run the whole method on built-in data (no files needed): synthesise a 4-camera capture of a "
      "procedural motion, self-calibrate, triangulate, train a small GRUA lifter in mv mode, infer on a "
      "held-out take from one camera, and score it. Each step prints its figures.",
      "demo"};
  DemoOptions o;
  app.add_option("--out", o.out_dir, "output directory")->capture_default_str();
  app.add_flag("--quick", o.quick, "smoke test: 4 s takes, a 32-wide model, 1 short epoch (about a minute)");
  app.add_option("--threads", o.threads, "CPU threads for calibration, training and inference")->capture_default_str();
  app.add_option("--seed", o.seed, "seed of the motions, the noise and the training")->capture_default_str();
  app.add_option("--noise-px", o.noise_px, "Gaussian 2D noise sigma, pixels")->capture_default_str();
  app.add_option("--outliers", o.outliers, "share of outlier 2D detections")->capture_default_str();
  app.add_option("--hidden", o.hidden, "lifter width (GRU hidden size and FC width)")->capture_default_str();
  app.add_option("--epochs", o.epochs, "training epochs at most")->capture_default_str();
  app.add_option("--steps", o.steps_per_epoch, "optimiser steps per epoch (batch 128)")->capture_default_str();
  app.add_option("--train-minutes", o.train_minutes,
                 "wall-clock budget of the training step, minutes: training stops with a checkpoint when it is "
                 "spent (--quick: at most 1)")
      ->capture_default_str();
  app.add_option("--take-seconds", o.take_seconds, "length of each training take, seconds")->capture_default_str();
  bool no_train = false;
  app.add_flag("--no-train", no_train, "stop after triangulation (steps 1-3)");
  return RunCommand(app, argc, argv, [&] {
    o.train = !no_train;
    MakeDirs(o.out_dir);
    WriteFileAtomic(JoinPath(o.out_dir, "demo_config.toml"), ResolvedConfig(app));
    RunDemoImpl(o);
  });
}

}  // namespace

int RunDemoCommand(int argc, char** argv) { return RunDemo(argc, argv); }

}  // namespace tripose
