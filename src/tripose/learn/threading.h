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
