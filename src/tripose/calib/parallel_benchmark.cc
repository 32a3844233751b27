// The cost of one ParallelFor call of 16 short tasks on 2 threads: on the
// persistent pool (what every caller uses) against starting and joining a
// thread per call (what ParallelFor did before the pool, written out here
// as the baseline), in the same process.
#include <benchmark/benchmark.h>

#include <atomic>
#include <cstdint>
#include <thread>
#include <vector>

#include "tripose/calib/parallel.h"

namespace tripose {
namespace {

constexpr int64_t kTasks = 16;

// A few hundred nanoseconds of work per task.
double Task(int64_t i) {
  double s = 0;
  for (int k = 0; k < 200; ++k) s += static_cast<double>((i + k) % 7) * 0.5;
  return s;
}

void BM_ParallelForPool(benchmark::State& state) {
  const int threads = static_cast<int>(state.range(0));
  std::vector<double> out(kTasks);
  for (auto _ : state) {
    ParallelFor(kTasks, threads, [&](int64_t i) { out[static_cast<size_t>(i)] = Task(i); });
    benchmark::DoNotOptimize(out.data());
  }
  state.counters["pool_workers"] = parallel_internal::PoolWorkers();
}

void BM_ParallelForThreadPerCall(benchmark::State& state) {
  const int threads = static_cast<int>(state.range(0));
  std::vector<double> out(kTasks);
  for (auto _ : state) {
    std::atomic<int64_t> next{0};
    auto work = [&] {
      for (int64_t i = next.fetch_add(1); i < kTasks; i = next.fetch_add(1)) out[static_cast<size_t>(i)] = Task(i);
    };
    std::vector<std::thread> helpers;
    for (int t = 1; t < threads; ++t) helpers.emplace_back(work);
    work();
    for (std::thread& t : helpers) t.join();
    benchmark::DoNotOptimize(out.data());
  }
}

BENCHMARK(BM_ParallelForPool)->Arg(1)->Arg(2)->ArgName("threads")->UseRealTime()->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_ParallelForThreadPerCall)->Arg(2)->ArgName("threads")->UseRealTime()->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace tripose

BENCHMARK_MAIN();
