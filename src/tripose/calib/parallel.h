// ParallelFor(n, threads, fn): calls fn(i) for i in [0, n) on up to
// `threads` threads, the caller's among them (dynamic scheduling). fn must be thread safe; the
// first exception thrown by fn is rethrown after every thread has finished.
//
// The helper threads come from one pool of persistent workers (as many as
// the machine has cores, less the caller's), which stay awake for a short
// while after a call: a loop of short parallel sections (the bundle
// adjustment's, six per iteration) no longer starts and joins a thread per
// section (about 60 us each on a 2-core machine, and a late start of the
// helper's share). Where the pool cannot serve a call (more threads asked
// than it has, a call from inside a pool worker or while another caller
// holds it, a forked child), the helpers are started as threads for that
// call, as before. Which threads run which i never changes a result in this
// project: every caller gives each i its own output or partial sum.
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

namespace parallel_internal {

// Runs work(ctx) on the caller and on `helpers` pool workers, returning
// when all have finished; false (nothing run) where the pool cannot serve
// the call. work must return only when there is nothing left to do.
bool RunOnPool(int helpers, void (*work)(void*), void* ctx);

// The pool's size (workers, without the caller); 0 before its first use.
int PoolWorkers();

}  // namespace parallel_internal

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
  using Work = decltype(work);
  if (!parallel_internal::RunOnPool(
          nt - 1, [](void* w) { (*static_cast<Work*>(w))(); }, &work)) {
    // The calling thread is one of the nt: nt - 1 are started.
    std::vector<std::thread> pool;
    for (int t = 1; t < nt; ++t) pool.emplace_back(work);
    work();
    for (auto& th : pool) th.join();
  }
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
