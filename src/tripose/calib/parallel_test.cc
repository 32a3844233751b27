// ParallelFor on the persistent pool and on its fallback (threads started
// for the call): every index once, errors, nested and concurrent callers,
// a forked child.
#include "tripose/calib/parallel.h"

#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdint>
#include <mutex>
#include <numeric>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

namespace tripose {
namespace {

// Every index exactly once, for n around the thread count and beyond.
bool EachOnce(int64_t n, int threads) {
  std::vector<std::atomic<int>> hits(static_cast<size_t>(n));
  for (auto& h : hits) h = 0;
  ParallelFor(n, threads, [&](int64_t i) { hits[static_cast<size_t>(i)].fetch_add(1); });
  for (const auto& h : hits)
    if (h.load() != 1) return false;
  return true;
}

TEST(ParallelFor, RunsEveryIndexOnceOnAnyThreadCount) {
  for (int threads : {1, 2, 3, 8}) {
    for (int64_t n : {0, 1, 2, 3, 17, 1000}) {
      EXPECT_TRUE(EachOnce(n, threads)) << n << " on " << threads;
    }
  }
  // Many short calls in a row (the pool's workers stay awake between them).
  for (int k = 0; k < 2000; ++k) {
    ASSERT_TRUE(EachOnce(16, 2)) << "call " << k;
  }
  if (std::thread::hardware_concurrency() >= 2) {
    EXPECT_GE(parallel_internal::PoolWorkers(), 1);
  }
}

TEST(ParallelFor, TheHelpersRunOnOtherThreads) {
  if (std::thread::hardware_concurrency() < 2) GTEST_SKIP() << "one core: no helper to see";
  // Each task waits until two different threads have taken tasks, so the
  // call finishes only if a helper really runs beside the caller.
  std::mutex mu;
  std::vector<std::thread::id> ids;
  std::atomic<int> distinct{0};
  ParallelFor(2, 2, [&](int64_t) {
    {
      std::lock_guard<std::mutex> lock(mu);
      const std::thread::id me = std::this_thread::get_id();
      if (std::find(ids.begin(), ids.end(), me) == ids.end()) ids.push_back(me);
      distinct = static_cast<int>(ids.size());
    }
    const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(10);
    while (distinct.load() < 2 && std::chrono::steady_clock::now() < until) std::this_thread::yield();
  });
  EXPECT_EQ(distinct.load(), 2);
}

TEST(ParallelFor, TheFirstErrorIsThrownAndThePoolStaysUsable) {
  for (int threads : {1, 2, 3}) {
    std::atomic<int> ran{0};
    try {
      ParallelFor(100, threads, [&](int64_t i) {
        ++ran;
        if (i == 10) throw std::runtime_error("task 10");
      });
      FAIL() << "expected an error";
    } catch (const std::runtime_error& e) {
      EXPECT_EQ(std::string(e.what()), "task 10");
    }
    EXPECT_GE(ran.load(), 1);
    EXPECT_TRUE(EachOnce(64, threads));
  }
}

TEST(ParallelForAll, RunsEveryTaskAndThrowsTheLowestIndexError) {
  for (int threads : {1, 2, 3}) {
    std::vector<std::atomic<int>> hits(50);
    for (auto& h : hits) h = 0;
    try {
      ParallelForAll(50, threads, [&](int64_t i) {
        hits[static_cast<size_t>(i)].fetch_add(1);
        if (i == 41 || i == 7 || i == 30) throw std::runtime_error("task " + std::to_string(i));
      });
      FAIL() << "expected an error";
    } catch (const std::runtime_error& e) {
      EXPECT_EQ(std::string(e.what()), "task 7") << threads << " threads";
    }
    for (const auto& h : hits) {
      EXPECT_EQ(h.load(), 1);
    }
  }
}

TEST(ParallelFor, NestedCallsAndCallersOnSeveralThreads) {
  // A call inside a task (on the caller and on a worker) starts threads of
  // its own; two threads calling at once share the pool or start threads.
  std::vector<int64_t> sums(8, 0);
  ParallelFor(8, 2, [&](int64_t k) {
    std::vector<int64_t> part(10, 0);
    ParallelFor(10, 2, [&](int64_t i) { part[static_cast<size_t>(i)] = i * (k + 1); });
    sums[static_cast<size_t>(k)] = std::accumulate(part.begin(), part.end(), int64_t{0});
  });
  for (int k = 0; k < 8; ++k) {
    EXPECT_EQ(sums[k], 45 * (k + 1));
  }
  std::atomic<int> bad{0};
  std::vector<std::thread> callers;
  for (int t = 0; t < 3; ++t)
    callers.emplace_back([&] {
      for (int k = 0; k < 300; ++k)
        if (!EachOnce(33, 2)) ++bad;
    });
  for (std::thread& t : callers) t.join();
  EXPECT_EQ(bad.load(), 0);
}

TEST(ParallelFor, WorksInAForkedChild) {
  ASSERT_TRUE(EachOnce(100, 2));  // the pool exists in the parent
  const pid_t pid = ::fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) _exit(EachOnce(100, 2) && EachOnce(5, 3) ? 0 : 1);  // the parent's workers are not here
  int status = 0;
  ASSERT_EQ(::waitpid(pid, &status, 0), pid);
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 0);
}

}  // namespace
}  // namespace tripose
