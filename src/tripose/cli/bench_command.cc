#include <iostream>

#include "tripose/pipeline/bench.h"
#include "tripose/cli/command.h"
#include "tripose/cli/commands.h"

namespace tripose {
namespace {

int RunBench(int argc, char** argv) {
  CLI::App app{
      "Benchmarks. `tripose bench lifter` times a lifter's training steps and inference batches on random "
      "inputs and prints one JSON line {\"train_samples_per_s\":..., \"infer_samples_per_s\":..., ...} "
      "(scripts/bench_lifter.sh compares it with the same network in PyTorch).",
      "bench"};
  app.require_subcommand(1);
  BenchLifterOptions o;
  CLI::App* lifter = app.add_subcommand("lifter", "training and inference throughput of a lifter (random inputs)");
  lifter->add_option("--model", o.model, "network: gru (GRUA), tcn (VideoPose3D) or single (GRUA, window 1)")
      ->capture_default_str();
  lifter->add_option("--hidden", o.hidden, "GRU width (FC 1000 at 1024, else the same) or TCN channels")
      ->capture_default_str();
  lifter->add_option("--window", o.window, "frames per sample (TCN: a power of 3)")->capture_default_str();
  lifter->add_option("--batch", o.batch, "samples per step")->capture_default_str();
  lifter->add_option("--threads", o.threads, "compute threads (OpenMP and OpenBLAS pools)")->capture_default_str();
  lifter->add_option("--warmup", o.warmup, "untimed steps before each timed phase")->capture_default_str();
  lifter->add_option("--iters", o.iters, "timed training steps")->capture_default_str();
  lifter->add_option("--infer-iters", o.infer_iters, "timed inference batches")->capture_default_str();
  lifter->add_option("--seed", o.seed, "random seed")->capture_default_str();
  lifter->add_option("--stream-frames", o.stream_frames,
                     "live phase (GRU kinds): frames pushed one at a time to the streaming lifter and, as the "
                     "baseline, lifted with their whole window; median ms per frame (0: skip)")
      ->capture_default_str();
  lifter->add_flag("--reference", o.reference,
                   "GRU kinds: time torch::nn::GRU and the plain head instead of the fused CPU paths");
  return RunCommand(app, argc, argv, [&] {
    if (lifter->parsed()) std::cout << RunBenchLifterImpl(o).ToJson() << std::endl;
  });
}

}  // namespace

int RunBenchCommand(int argc, char** argv) { return RunBench(argc, argv); }

}  // namespace tripose
