#include "tripose/pipeline/bench.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <ctime>
#include <vector>

#include <nlohmann/json.hpp>

#include "tripose/core/error.h"

#ifdef TRIPOSE_HAVE_TORCH
#include <c10/core/InferenceMode.h>
#include <torch/torch.h>
#include <torch/version.h>

#include "tripose/learn/losses.h"
#include "tripose/learn/models.h"
#include "tripose/learn/streaming.h"
#include "tripose/learn/threading.h"
#endif

namespace tripose {

void BenchLifterOptions::Check() const {
#ifdef TRIPOSE_HAVE_TORCH
  ParseLifterKind(model, "bench lifter --model");
#else
  TRIPOSE_CHECK(model == "gru" || model == "tcn" || model == "single",
                "bench lifter --model: the lifter must be gru, tcn or single, got '" << model << "'");
#endif
  TRIPOSE_CHECK(hidden >= 1, "bench lifter --hidden: expected >= 1, got " << hidden);
  TRIPOSE_CHECK(window >= 1, "bench lifter --window: expected >= 1, got " << window);
  TRIPOSE_CHECK(batch >= 1, "bench lifter --batch: expected >= 1, got " << batch);
  TRIPOSE_CHECK(threads >= 1, "bench lifter --threads: expected >= 1, got " << threads);
  TRIPOSE_CHECK(warmup >= 0, "bench lifter --warmup: expected >= 0, got " << warmup);
  TRIPOSE_CHECK(iters >= 1, "bench lifter --iters: expected >= 1, got " << iters);
  TRIPOSE_CHECK(infer_iters >= 1, "bench lifter --infer-iters: expected >= 1, got " << infer_iters);
  TRIPOSE_CHECK(stream_frames >= 0, "bench lifter --stream-frames: expected >= 0, got " << stream_frames);
}

std::string BenchLifterResult::ToJson() const {
  nlohmann::ordered_json j;
  j["train_samples_per_s"] = train_samples_per_s;
  j["infer_samples_per_s"] = infer_samples_per_s;
  if (stream_ms_per_frame > 0) {
    j["stream_ms_per_frame"] = stream_ms_per_frame;
    j["window_ms_per_frame"] = window_ms_per_frame;
    j["stream_frames"] = options.stream_frames;
  }
  j["model"] = options.model;
  j["hidden"] = options.hidden;
  j["fc_width"] = fc_width;
  j["window"] = options.window;
  j["batch"] = options.batch;
  j["threads"] = options.threads;
  j["parameters"] = parameters;
  j["train_steps"] = options.iters;
  j["infer_batches"] = options.infer_iters;
  j["warmup"] = options.warmup;
  j["train_seconds"] = train_seconds;
  j["infer_seconds"] = infer_seconds;
  j["parallel_for_threads"] = parallel_for_threads;
  j["train_cpu_seconds"] = train_cpu_seconds;
  j["train_forward_seconds"] = train_forward_seconds;
  j["train_backward_seconds"] = train_backward_seconds;
  j["train_optimizer_seconds"] = train_optimizer_seconds;
  j["infer_cpu_seconds"] = infer_cpu_seconds;
  j["first_loss"] = first_loss;
  j["last_loss"] = last_loss;
  j["blas"] = blas;
  j["path"] = options.reference ? "reference" : "fused";
  j["torch"] = torch_version;
  return j.dump();
}

#ifdef TRIPOSE_HAVE_TORCH

namespace {

// CPU seconds of the whole process (every thread).
double ProcessCpuSeconds() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

}  // namespace

BenchLifterResult RunBenchLifterImpl(const BenchLifterOptions& options) {
  options.Check();
  using Clock = std::chrono::steady_clock;
  SetComputeThreads(options.threads);
  torch::manual_seed(options.seed);
  LifterSpec spec;
  spec.kind = ParseLifterKind(options.model, "bench lifter --model");
  spec.window = options.window;
  spec.hidden = options.hidden;
  std::shared_ptr<LifterImpl> net = MakeLifter(spec);
  const int64_t T = net->window();  // 1 for "single"
  BenchLifterResult r;
  r.options = options;
  r.options.window = T;
  r.fc_width = options.model == "tcn" ? 0 : ResolveGruOptions(spec).fc_width();
  r.parameters = CountParameters(*net);
  r.blas = BlasDescription();
  r.parallel_for_threads = ParallelForThreads();
  r.torch_version = TORCH_VERSION;

  auto* gru = dynamic_cast<GruLifterImpl*>(net.get());
  auto forward = [&](const torch::Tensor& in) {
    return options.reference && gru ? gru->ForwardReference(in) : net->forward(in);
  };
  const torch::Tensor x = torch::randn({options.batch, T, 17, 2});
  const torch::Tensor target = 0.3 * torch::randn({options.batch, 17, 3});

  // Training.
  net->train();
  torch::optim::Adam opt(net->parameters(), torch::optim::AdamOptions(1e-3));
  // Each phase is timed on its own (CPU work is synchronous): where a
  // training step's time goes.
  double t_forward = 0, t_backward = 0, t_optimizer = 0;
  auto step = [&]() {
    const auto a = Clock::now();
    opt.zero_grad();
    torch::Tensor loss = TriangulationLoss(forward(x), target);
    const auto b = Clock::now();
    loss.backward();
    const auto c = Clock::now();
    opt.step();
    const auto d = Clock::now();
    t_forward += std::chrono::duration<double>(b - a).count();
    t_backward += std::chrono::duration<double>(c - b).count();
    t_optimizer += std::chrono::duration<double>(d - c).count();
    return loss.item<double>();
  };
  bool first = true;
  for (int i = 0; i < options.warmup; ++i) {
    const double l = step();
    if (first) r.first_loss = l, first = false;
  }
  t_forward = t_backward = t_optimizer = 0;
  double cpu0 = ProcessCpuSeconds();
  auto t0 = Clock::now();
  for (int i = 0; i < options.iters; ++i) {
    r.last_loss = step();
    if (first) r.first_loss = r.last_loss, first = false;
  }
  r.train_seconds = std::chrono::duration<double>(Clock::now() - t0).count();
  r.train_cpu_seconds = ProcessCpuSeconds() - cpu0;
  r.train_forward_seconds = t_forward;
  r.train_backward_seconds = t_backward;
  r.train_optimizer_seconds = t_optimizer;

  // Inference.
  net->eval();
  {
    c10::InferenceMode guard;
    torch::Tensor y;
    for (int i = 0; i < options.warmup; ++i) y = forward(x);
    cpu0 = ProcessCpuSeconds();
    t0 = Clock::now();
    for (int i = 0; i < options.infer_iters; ++i) y = forward(x);
    r.infer_seconds = std::chrono::duration<double>(Clock::now() - t0).count();
    r.infer_cpu_seconds = ProcessCpuSeconds() - cpu0;
    TRIPOSE_CHECK(y.size(0) == options.batch, "bench lifter: unexpected output " << y.sizes());
  }
  // Live: one frame at a time, batch 1.
  if (gru && options.stream_frames > 0) {
    LifterSpec live = spec;
    live.causal = true;
    live.input = LifterInputNorm::kFrame;
    StreamingLifter stream(net, live, 1920, 1080);
    std::vector<float> kp(17 * 3);
    float pose[17 * 3];
    std::vector<double> ts, tw;
    torch::Tensor window = torch::zeros({1, T, 17, 2});
    const torch::Tensor conf = torch::ones({1, T, 17});
    for (int f = 0; f < options.warmup + options.stream_frames; ++f) {
      for (int j = 0; j < 17; ++j) {
        kp[j * 3] = 960 + 200 * std::sin(0.05 * f + j);
        kp[j * 3 + 1] = 540 + 300 * std::cos(0.03 * f + 0.5 * j);
        kp[j * 3 + 2] = 0.9f;
      }
      auto a = Clock::now();
      stream.Push(kp.data(), pose);
      auto b = Clock::now();
      {
        c10::InferenceMode guard;
        window = torch::roll(window, -1, 1);
        torch::Tensor y = net->forward(LifterInput(window, conf, live));
        TRIPOSE_CHECK(y.size(0) == 1, "bench lifter: unexpected output " << y.sizes());
      }
      auto c = Clock::now();
      if (f >= options.warmup) {
        ts.push_back(std::chrono::duration<double, std::milli>(b - a).count());
        tw.push_back(std::chrono::duration<double, std::milli>(c - b).count());
      }
    }
    auto median = [](std::vector<double> v) {
      std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
      return v[v.size() / 2];
    };
    r.stream_ms_per_frame = median(ts);
    r.window_ms_per_frame = median(tw);
  }
  r.train_samples_per_s = static_cast<double>(options.batch) * options.iters / r.train_seconds;
  r.infer_samples_per_s = static_cast<double>(options.batch) * options.infer_iters / r.infer_seconds;
  return r;
}

#else

BenchLifterResult RunBenchLifterImpl(const BenchLifterOptions& options) {
  options.Check();
  TRIPOSE_FAIL("bench lifter: this tripose was built without LibTorch (TRIPOSE_WITH_TORCH=OFF)");
}

#endif

}  // namespace tripose
