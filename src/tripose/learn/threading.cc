#include "tripose/learn/threading.h"

#include <dlfcn.h>
#if defined(__GLIBC__)
#include <malloc.h>
#endif

#include <ATen/Parallel.h>

#include <atomic>
#include <vector>

#include "tripose/core/error.h"

namespace tripose {
namespace {

using SetThreadsFn = void (*)(int);
using GetThreadsFn = int (*)();
using GetStringFn = char* (*)();

template <typename Fn>
Fn Lookup(const char* name) {
  return reinterpret_cast<Fn>(dlsym(RTLD_DEFAULT, name));
}

}  // namespace

int BlasThreads() {
  static const auto fn = Lookup<GetThreadsFn>("openblas_get_num_threads");
  return fn ? fn() : -1;
}

bool SetBlasThreads(int threads) {
  static const auto fn = Lookup<SetThreadsFn>("openblas_set_num_threads");
  if (!fn || threads < 1) return false;
  fn(threads);
  return true;
}

std::string BlasDescription() {
  static const auto config = Lookup<GetStringFn>("openblas_get_config");
  static const auto core = Lookup<GetStringFn>("openblas_get_corename");
  std::string s = config ? config() : "unknown BLAS";
  if (config && core) s += std::string(" core ") + core();
  // Which library the process's sgemm_ binds to (another BLAS pulled in by a
  // dependency could shadow OpenBLAS).
  Dl_info info;
  void* sgemm = dlsym(RTLD_DEFAULT, "sgemm_");
  if (sgemm && dladdr(sgemm, &info) && info.dli_fname) s += std::string("; sgemm_ from ") + info.dli_fname;
  return s;
}

void SetComputeThreads(int threads) {
  TRIPOSE_CHECK(threads >= 1, "threads: expected >= 1, got " << threads);
  at::set_num_threads(threads);
  try {
    at::set_num_interop_threads(threads);
  } catch (const std::exception&) {
    // Already started (set once per process); the intra-op count is what matters here.
  }
  SetBlasThreads(threads);
}

int ParallelForThreads() {
  const int n = at::get_num_threads();
  std::vector<std::atomic<int>> ran(static_cast<size_t>(n));
  at::parallel_for(0, n, 1, [&](int64_t begin, int64_t end) {
    const int id = at::get_thread_num();
    if (id >= 0 && id < n) ran[static_cast<size_t>(id)] += static_cast<int>(end - begin);
  });  // ATen hands thread t the chunk [t, t + 1); run serially, thread 0 gets [0, n)
  int used = 0;
  for (const auto& r : ran) used += r.load() > 0;
  return used;
}

void KeepLargeAllocations() {
#if defined(__GLIBC__)
  mallopt(M_MMAP_THRESHOLD, 32 << 20);  // glibc's upper limit (HEAP_MAX_SIZE / 2 on 64-bit)
  mallopt(M_TRIM_THRESHOLD, -1);        // never give the top of the heap back
#endif
}

ScopedBlasThreads::ScopedBlasThreads(int threads) : previous_(BlasThreads()) {
  if (previous_ > 0 && previous_ != threads) SetBlasThreads(threads);
}

ScopedBlasThreads::~ScopedBlasThreads() {
  if (previous_ > 0 && BlasThreads() != previous_) SetBlasThreads(previous_);
}

}  // namespace tripose
