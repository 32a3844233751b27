// `tripose bench lifter`: training and inference throughput of a lifter on
// random inputs, for comparison with the same network in PyTorch
// (scripts/bench_lifter_vs_pytorch.py runs both and prints the ratio).
//
// Timing method (the Python side does the same):
//   train: model.train(), Adam(lr 1e-3); one fixed random batch x (B, T, 17, 2)
//          ~ N(0, 1) and target (B, 17, 3) ~ 0.3 N(0, 1); a step is
//          zero_grad, forward, root-relative MPJPE, backward, Adam step.
//          `warmup` untimed steps, then `iters` timed steps.
//   infer: model.eval() under InferenceMode: `warmup` untimed forward
//          passes, then `infer_iters` timed ones.
//   samples/s = batch * timed steps / wall-clock seconds (steady clock).
//   live:  GRU kinds, `stream_frames` frames pushed one at a time, batch 1:
//          the streaming lifter (learn/streaming.h: one batch-T GRU step per
//          frame, the same weights with causal per-frame semantics) against
//          the baseline of lifting each new frame's whole window (T GRU steps,
//          the offline path at batch 1), in the same process; milliseconds
//          per frame (median over the frames after `warmup`).
// Threads: SetComputeThreads(threads) (learn/threading.h): the OpenMP pool
// and the OpenBLAS pool both get `threads`.
#pragma once

#include <cstdint>
#include <string>

namespace tripose {

struct BenchLifterOptions {
  std::string model = "gru";  // gru | tcn | single
  int64_t hidden = 1024;      // GRU width (FC 1000 at 1024, else = hidden) or TCN channels
  int64_t window = 27;        // frames per sample (the TCN needs a power of 3)
  int64_t batch = 64;         // samples per step
  int threads = 2;            // compute threads (>= 1)
  int warmup = 2;             // untimed steps before each timed phase (>= 0)
  int iters = 10;             // timed training steps (>= 1)
  int infer_iters = 20;       // timed inference batches (>= 1)
  uint64_t seed = 0;          // torch::manual_seed
  bool reference = false;     // GRU kinds: time GruLifter::ForwardReference (torch::nn::GRU and the
                              // plain head) instead of the fused CPU paths
  int stream_frames = 200;    // live phase: frames pushed one at a time (0: skip; GRU kinds only)
  void Check() const;
};

struct BenchLifterResult {
  BenchLifterOptions options;
  int64_t fc_width = 0;      // resolved FC width (GRU kinds; 0 for the TCN)
  int64_t parameters = 0;    // scalar parameters of the network
  double train_seconds = 0;  // wall-clock of the timed training steps
  double infer_seconds = 0;  // wall-clock of the timed inference batches
  // Process CPU time (all threads) over the same phases: cpu / wall is how
  // many cores the phase kept busy, whatever the thread settings claim.
  int parallel_for_threads = 0;  // learn/threading.h ParallelForThreads(): threads the fused paths really use
  double train_cpu_seconds = 0;
  double infer_cpu_seconds = 0;
  // The timed training steps split by phase (their sum is train_seconds up
  // to the loss read-out): zero_grad + forward + loss, backward, Adam step.
  double train_forward_seconds = 0;
  double train_backward_seconds = 0;
  double train_optimizer_seconds = 0;
  double train_samples_per_s = 0;
  double infer_samples_per_s = 0;
  double stream_ms_per_frame = 0;  // live: streaming lifter, median ms per pushed frame (0: not run)
  double window_ms_per_frame = 0;  // live baseline: the whole window lifted per frame, median ms
  double first_loss = 0;  // MPJPE (m) of the first warm-up (or timed) step
  double last_loss = 0;   // MPJPE (m) of the last timed step
  std::string blas;       // BLAS in the process (learn/threading.h)
  std::string torch_version;
  // One JSON line: {"train_samples_per_s":..., "infer_samples_per_s":..., ...}.
  std::string ToJson() const;
};

// Throws Error on bad options or when built without LibTorch.
BenchLifterResult RunBenchLifterImpl(const BenchLifterOptions& options);

}  // namespace tripose
