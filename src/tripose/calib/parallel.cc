#include "tripose/calib/parallel.h"

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <cstdlib>
#include <string>

namespace tripose {
namespace parallel_internal {

namespace {

// How long a worker keeps looking for the next call before it sleeps.
constexpr auto kSpin = std::chrono::microseconds(200);

thread_local bool t_pool_worker = false;  // this thread is one of the pool's workers
thread_local bool t_pool_caller = false;  // this thread is inside a call it made on the pool

class Pool {
 public:
  explicit Pool(int workers) : pid_(::getpid()) {
    for (int k = 0; k < workers; ++k) threads_.emplace_back([this] { Loop(); });
    for (std::thread& t : threads_) t.detach();  // the pool lives as long as the process
  }

  int size() const { return static_cast<int>(threads_.size()); }

  bool Run(int helpers, void (*work)(void*), void* ctx) {
    // A nested call (from a worker, or from the caller inside its own call)
    // and a forked child (the workers are the parent's) start threads.
    if (helpers > size() || t_pool_worker || t_pool_caller || ::getpid() != pid_) return false;
    std::unique_lock<std::mutex> caller(caller_mu_, std::try_to_lock);
    if (!caller.owns_lock()) return false;  // another thread's call holds the pool
    t_pool_caller = true;
    {
      std::lock_guard<std::mutex> lock(mu_);
      work_ = work;
      ctx_ = ctx;
      wanted_ = helpers;
      generation_.fetch_add(1, std::memory_order_release);
      // Wake no more sleepers than the call takes (a spinning worker may
      // take a place first; the others go back to sleep after their spin).
      for (int k = 0; k < std::min(helpers, sleeping_); ++k) wake_.notify_one();
    }
    work(ctx);
    // No helper joins after this; wait for those inside.
    std::unique_lock<std::mutex> lock(mu_);
    wanted_ = 0;
    done_.wait(lock, [this] { return active_ == 0; });
    work_ = nullptr;
    ctx_ = nullptr;
    t_pool_caller = false;
    return true;
  }

 private:
  void Loop() {
    t_pool_worker = true;
    uint64_t seen = generation_.load(std::memory_order_acquire);
    for (;;) {
      // A short spin for the next call (a loop of parallel sections makes
      // the next one within microseconds), then sleep.
      const auto until = std::chrono::steady_clock::now() + kSpin;
      while (generation_.load(std::memory_order_acquire) == seen && std::chrono::steady_clock::now() < until)
        std::this_thread::yield();
      void (*work)(void*) = nullptr;
      void* ctx = nullptr;
      {
        std::unique_lock<std::mutex> lock(mu_);
        if (generation_.load(std::memory_order_relaxed) == seen) {
          ++sleeping_;
          wake_.wait(lock, [&] { return generation_.load(std::memory_order_relaxed) != seen; });
          --sleeping_;
        }
        seen = generation_.load(std::memory_order_relaxed);
        if (wanted_ == 0) continue;  // the call is over, or has its helpers
        --wanted_;
        ++active_;
        work = work_;
        ctx = ctx_;
      }
      work(ctx);
      std::lock_guard<std::mutex> lock(mu_);
      if (--active_ == 0) done_.notify_one();
    }
  }

  const pid_t pid_;
  std::vector<std::thread> threads_;
  std::mutex caller_mu_;  // one caller at a time
  std::mutex mu_;         // guards what follows, and generation_'s changes
  std::condition_variable wake_, done_;
  std::atomic<uint64_t> generation_{0};  // one per call
  int wanted_ = 0;                       // helpers the current call still takes
  int active_ = 0;                       // helpers inside the current call
  int sleeping_ = 0;
  void (*work_)(void*) = nullptr;
  void* ctx_ = nullptr;
};

std::atomic<Pool*> g_pool{nullptr};
std::mutex g_pool_mu;

Pool* GetPool() {
  Pool* p = g_pool.load(std::memory_order_acquire);
  if (p) return p;
  std::lock_guard<std::mutex> lock(g_pool_mu);
  p = g_pool.load(std::memory_order_relaxed);
  if (!p) {
    const int cores = static_cast<int>(std::thread::hardware_concurrency());
    // Never freed: detached workers may still be waiting at exit.
    p = new Pool(std::max(1, cores - 1));
    g_pool.store(p, std::memory_order_release);
  }
  return p;
}

// TRIPOSE_THREAD_POOL=off: every call starts its threads (the behaviour
// before the pool; for comparisons, and a way out should the pool misbehave).
bool PoolDisabled() {
  static const bool off = [] {
    const char* v = std::getenv("TRIPOSE_THREAD_POOL");
    return v && std::string(v) == "off";
  }();
  return off;
}

}  // namespace

bool RunOnPool(int helpers, void (*work)(void*), void* ctx) {
  if (helpers <= 0) {
    work(ctx);
    return true;
  }
  if (PoolDisabled()) return false;
  return GetPool()->Run(helpers, work, ctx);
}

int PoolWorkers() {
  const Pool* p = g_pool.load(std::memory_order_acquire);
  return p ? p->size() : 0;
}

}  // namespace parallel_internal
}  // namespace tripose
