// CPU thread settings for LibTorch work.
//
// Debian's LibTorch runs element-wise and convolution work on an OpenMP pool
// (at::set_num_threads) but its float GEMMs on the system BLAS, here
// OpenBLAS (pthreads), which keeps a pool of its own. SetComputeThreads sets
// both pools to the same count. The BLAS is found at run time through the
// process's symbols (openblas_set_num_threads), so nothing links OpenBLAS
// directly; with another BLAS the BLAS functions report "not OpenBLAS" and
// change nothing.
#pragma once

#include <string>

namespace tripose {

// at::set_num_threads(threads), at::set_num_interop_threads(threads) (only
// possible before the first inter-op task: later calls are ignored) and the
// OpenBLAS pool. threads >= 1; throws Error otherwise.
void SetComputeThreads(int threads);

// OpenBLAS's thread count; -1 when the BLAS in the process is not OpenBLAS.
int BlasThreads();
// Sets OpenBLAS's thread count; false (and nothing changes) when not OpenBLAS.
bool SetBlasThreads(int threads);
// "OpenBLAS <config> core <name>; sgemm_ from <library>" (or "unknown BLAS; ...").
std::string BlasDescription();

// How many threads an at::parallel_for compiled in this library really
// spreads over with the current at::get_num_threads(): ATen's parallel_for is
// an inline template that runs serially in code compiled without OpenMP, so
// this is the check that the learning layer's own parallel loops (the fused
// GRU) use the threads asked for.
int ParallelForThreads();

// Keeps freed large blocks in the process (glibc: mmap threshold at its
// 32 MiB maximum, no trimming) so that the tensors a training step allocates
// and frees (gates, gradients: up to ~21 MB at full size) reuse memory
// instead of being mapped and page-faulted afresh every step. Measured on the
// full-size GRUA, batch 64, 1 thread (`bench lifter --iters 6
// --infer-iters 10`): minor page faults 614k per run without it, 143k with
// it; system time 2.2 s -> 0.7 s. Process-wide; call once at start-up. No-op
// where the C library is not glibc.
void KeepLargeAllocations();

// Sets the OpenBLAS pool for a scope and restores it afterwards.
class ScopedBlasThreads {
 public:
  explicit ScopedBlasThreads(int threads);
  ~ScopedBlasThreads();
  ScopedBlasThreads(const ScopedBlasThreads&) = delete;
  ScopedBlasThreads& operator=(const ScopedBlasThreads&) = delete;

 private:
  int previous_ = -1;
};

}  // namespace tripose
