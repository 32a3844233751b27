// ParallelFor(n, threads, fn): calls fn(i) for i in [0, n) on up to
// `threads` threads, the caller's among them (dynamic scheduling). fn must be thread safe; the
// first exception thrown by fn is rethrown after every thread has joined.
//
// ParallelForAll(n, threads, fn): the same, but every fn(i) runs even when
// some throw, and the exception rethrown is that of the lowest i: the
// error a caller reports (reading or writing files, say) does not depend
// on the thread count or the scheduling.
#pragma once

#include <algorithm>
#include <atomic>
#include <cstdint>
#include <exception>
#include <mutex>
#include <thread>
#include <vector>

namespace tripose {

template <typename Fn>
void ParallelFor(int64_t n, int threads, Fn&& fn) {
  const int nt = static_cast<int>(std::max<int64_t>(1, std::min<int64_t>(threads, n)));
  if (nt <= 1) {
    for (int64_t i = 0; i < n; ++i) fn(i);
    return;
  }
  std::atomic<int64_t> next{0};
  std::exception_ptr error;
  std::mutex mu;
  auto work = [&]() {
    for (;;) {
      const int64_t i = next.fetch_add(1);
      if (i >= n) return;
      try {
        fn(i);
      } catch (...) {
        std::lock_guard<std::mutex> lock(mu);
        if (!error) error = std::current_exception();
        next = n;
        return;
      }
    }
  };
  // The calling thread is one of the nt: nt - 1 are started.
  std::vector<std::thread> pool;
  for (int t = 1; t < nt; ++t) pool.emplace_back(work);
  work();
  for (auto& th : pool) th.join();
  if (error) std::rethrow_exception(error);
}

template <typename Fn>
void ParallelForAll(int64_t n, int threads, Fn&& fn) {
  std::vector<std::exception_ptr> errors(static_cast<size_t>(std::max<int64_t>(0, n)));
  ParallelFor(n, threads, [&](int64_t i) {
    try {
      fn(i);
    } catch (...) {
      errors[static_cast<size_t>(i)] = std::current_exception();
    }
  });
  for (const std::exception_ptr& e : errors)
    if (e) std::rethrow_exception(e);
}

}  // namespace tripose
