// SPDX-License-Identifier: MIT
// ThreadPool: a persistent pool with a static-partition parallel_for that never allocates.
#pragma once

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstddef>
#include <memory>
#include <mutex>
#include <new>
#include <thread>
#include <type_traits>
#include <utility>

#include "adapt3r/config.hpp"
#include "adapt3r/core/index.hpp"
#include "adapt3r/core/result.hpp"

// Worker placement (see ThreadPool): Linux with the GNU scheduling extensions (sched_getcpu,
// cpu_set_t), unless ADAPT3R_THREAD_POOL_NO_PLACEMENT is defined.
#if defined(__linux__) && defined(_GNU_SOURCE) && !defined(ADAPT3R_THREAD_POOL_NO_PLACEMENT)
#  include <sched.h>
#  define ADAPT3R_THREAD_POOL_PLACEMENT 1
#else
#  define ADAPT3R_THREAD_POOL_PLACEMENT 0
#endif

namespace adapt3r {

namespace detail {
/// One pause of a polling loop: tells the core that this is a spin.
inline void cpu_relax() noexcept {
#if defined(__x86_64__) || defined(__i386__)
  __builtin_ia32_pause();
#elif defined(__aarch64__) || (defined(__arm__) && defined(__ARM_ARCH) && __ARM_ARCH >= 7)
  __asm__ __volatile__("yield");
#endif
}
}  // namespace detail

/// A fixed set of worker threads that run `parallel_for` jobs; the calling thread takes part.
///
/// Partition: `parallel_for(n_tasks, fn)` gives participant p (0 = the caller) the contiguous task
/// range [p·n/T, (p+1)·n/T) with T = min(threads(), n_tasks). The partition depends only on
/// n_tasks and the thread count, never on timing, so work that writes disjoint outputs per task
/// gives bitwise identical results for any thread count.
///
/// threads() == 1 creates no thread at all: jobs run inline on the caller.
///
/// Waiting: after a job, workers poll for up to spin_time (200 µs) before blocking on a
/// condition variable, so the dispatches of consecutive layers do not each pay a wake-up; an
/// idle pool sleeps. The caller waits for the workers the same way. The first spin_pauses polls
/// only pause the core (about 5 µs); the rest yield it, a system call each, which in this VM
/// took a third of a 2-thread ACT head's time when jobs are a few µs apart (docs/compute.md).
///
/// Placement (Linux): a worker that starts a job on the CPU the dispatching thread was on moves
/// itself to the other CPUs the process had when the pool was made (sched_setaffinity; never
/// outside that set, nothing if it is a single CPU). A polling worker that lands on the caller's
/// CPU (a condition-variable wake-up often puts it there) is never migrated by the scheduler,
/// being always cache-hot, and short jobs then ran one share after the other: two 19 µs tasks
/// took 42 µs, 22 µs with the move (docs/compute.md). Define ADAPT3R_THREAD_POOL_NO_PLACEMENT to
/// leave placement to the scheduler alone. Placement never changes results, only speed.
///
/// Thread-safety: one parallel_for at a time per pool (calls from several threads are
/// serialised by an internal lock; a task must not call parallel_for on its own pool).
/// Lifetime: the destructor joins the workers; no job may be running.
class ThreadPool {
 public:
  /// Creates a pool of `n_threads` participants (the caller plus n_threads - 1 workers).
  /// `n_threads` <= 0 means std::thread::hardware_concurrency(). Never throws: if the system
  /// refuses memory for the pool's state or a thread, the pool keeps what it got and threads()
  /// reports the count actually available (1 without state). (Without exceptions, a std::thread
  /// the system refuses terminates in the standard library; nothing else does.)
  explicit ThreadPool(int n_threads = 1) noexcept {
    if (n_threads <= 0) n_threads = static_cast<int>(std::thread::hardware_concurrency());
    if (n_threads <= 1) return;
    state_.reset(new (std::nothrow) State);
#if ADAPT3R_THREAD_POOL_PLACEMENT
    if (state_) {
      CPU_ZERO(&state_->process_cpus);
      state_->placement =
          sched_getaffinity(0, sizeof state_->process_cpus, &state_->process_cpus) == 0 &&
          CPU_COUNT(&state_->process_cpus) > 1;
    }
#endif
    workers_.reset(new (std::nothrow) std::thread[to_size(n_threads - 1)]);
    if (!state_ || !workers_) {
      state_.reset();
      workers_.reset();
      return;
    }
    for (int w = 1; w < n_threads; ++w) {
      if (!spawn(w)) break;
    }
    state_->n_participants = n_workers_ + 1;
  }

  /// A pool of `n_threads` participants on the heap, for a workspace to own: nullptr when
  /// n_threads <= 1 (the caller alone needs no pool), an error when the system has no memory for
  /// it. Never throws.
  [[nodiscard]] static Result<std::unique_ptr<ThreadPool>> create(int n_threads) {
    std::unique_ptr<ThreadPool> pool;
    if (n_threads <= 1) return pool;
    pool.reset(new (std::nothrow) ThreadPool(n_threads));
    if (!pool) return make_error(ErrorCode::invalid_argument, "cannot allocate a thread pool");
    return pool;
  }

  ThreadPool(const ThreadPool&) = delete;
  ThreadPool& operator=(const ThreadPool&) = delete;
  ThreadPool(ThreadPool&& other) noexcept
      : state_(std::move(other.state_)),
        workers_(std::move(other.workers_)),
        n_workers_(std::exchange(other.n_workers_, 0)) {}
  ThreadPool& operator=(ThreadPool&& other) noexcept {
    if (this != &other) {
      shutdown();
      state_ = std::move(other.state_);
      workers_ = std::move(other.workers_);
      n_workers_ = std::exchange(other.n_workers_, 0);
    }
    return *this;
  }
  ~ThreadPool() { shutdown(); }

  /// Returns the number of participants (caller included); 1 means "no threads".
  [[nodiscard]] int threads() const noexcept { return state_ ? state_->n_participants : 1; }

  /// Calls fn(begin, end) once per participant with its static task range (empty ranges are
  /// skipped) and returns when all are done. `fn` must be noexcept in spirit: it must not throw.
  /// Never allocates: `fn` is passed by reference through a function pointer.
  template <class Fn>
  void parallel_for(std::size_t n_tasks, Fn&& fn) noexcept {
    using F = std::remove_reference_t<Fn>;
    run(n_tasks, &trampoline<F>, const_cast<void*>(static_cast<const void*>(&fn)));
  }

  /// Calls fn(task) for every task in [0, n_tasks), statically partitioned as parallel_for.
  template <class Fn>
  void for_each_task(std::size_t n_tasks, Fn&& fn) noexcept {
    parallel_for(n_tasks, [&fn](std::size_t begin, std::size_t end) {
      for (std::size_t t = begin; t < end; ++t) fn(t);
    });
  }

  /// How long a waiting thread polls before it blocks ...
  static constexpr std::chrono::microseconds spin_time{200};
  /// ... of which this many first polls only pause the core, without a system call.
  static constexpr int spin_pauses = 256;

  /// Returns participant p's range [first, second) of n_tasks split over n_parts (the rule above).
  [[nodiscard]] static std::pair<std::size_t, std::size_t> partition(std::size_t n_tasks,
                                                                     std::size_t n_parts,
                                                                     std::size_t p) noexcept {
    return {n_tasks * p / n_parts, n_tasks * (p + 1) / n_parts};
  }

 private:
  using JobFn = void (*)(void* ctx, std::size_t begin, std::size_t end);

  template <class F>
  static void trampoline(void* ctx, std::size_t begin, std::size_t end) {
    (*static_cast<F*>(ctx))(begin, end);
  }

  struct State {
    std::mutex dispatch;  // serialises concurrent parallel_for callers
    std::mutex mutex;
    std::condition_variable wake;
    std::condition_variable done;
    JobFn fn = nullptr;
    void* ctx = nullptr;
    std::size_t n_tasks = 0;
    int n_active = 0;  // participants in the current job (<= n_participants)
    int n_participants = 1;
    std::atomic<unsigned> generation{0};
    std::atomic<int> remaining{0};
    bool stop = false;
#if ADAPT3R_THREAD_POOL_PLACEMENT
    bool placement = false;  // the process may run on more than one CPU
    int caller_cpu = -1;     // where the current job was dispatched from
    cpu_set_t process_cpus;  // the CPUs the process had when the pool was made
#endif
  };

  bool spawn(int index) noexcept {
    std::thread& slot = workers_[to_size(n_workers_)];
#if ADAPT3R_HAS_EXCEPTIONS
    try {
      slot = std::thread(&ThreadPool::worker_loop, state_.get(), index);
    } catch (...) {
      return false;
    }
#else
    slot = std::thread(&ThreadPool::worker_loop, state_.get(), index);
#endif
    ++n_workers_;
    return true;
  }

  // Placement (class comment): off the dispatching thread's CPU, within the process's CPUs.
  static void keep_off_caller_cpu(const State* s) noexcept {
#if ADAPT3R_THREAD_POOL_PLACEMENT
    const int cpu = s->caller_cpu;
    if (!s->placement || cpu < 0 || cpu >= CPU_SETSIZE || sched_getcpu() != cpu) return;
    cpu_set_t target = s->process_cpus;
    CPU_CLR(static_cast<std::size_t>(cpu), &target);
    if (CPU_COUNT(&target) > 0) (void)sched_setaffinity(0, sizeof target, &target);
#else
    (void)s;
#endif
  }

  static void run_share(State* s, int p) noexcept {
    const auto [b, e] = partition(s->n_tasks, to_size(s->n_active), to_size(p));
    if (b < e) s->fn(s->ctx, b, e);
  }

  static void worker_loop(State* s, int index) noexcept {
    unsigned seen = 0;
    for (;;) {
      // Spin briefly: consecutive layers dispatch within microseconds, and a condition-variable
      // wake-up costs tens of them. Then block, so idle pools do not burn a core.
      unsigned gen = s->generation.load(std::memory_order_acquire);
      for (int i = 0; gen == seen && i < spin_pauses; ++i) {
        detail::cpu_relax();
        gen = s->generation.load(std::memory_order_acquire);
      }
      if (gen == seen) {
        const auto deadline = std::chrono::steady_clock::now() + spin_time;
        do {
          std::this_thread::yield();
          gen = s->generation.load(std::memory_order_acquire);
        } while (gen == seen && std::chrono::steady_clock::now() < deadline);
      }
      if (gen == seen) {
        std::unique_lock<std::mutex> lock(s->mutex);
        s->wake.wait(
            lock, [&] { return s->stop || s->generation.load(std::memory_order_acquire) != seen; });
        if (s->stop) return;
        gen = s->generation.load(std::memory_order_acquire);
      }
      seen = gen;
      if (index < s->n_active) {
        keep_off_caller_cpu(s);
        run_share(s, index);
      }
      if (s->remaining.fetch_sub(1, std::memory_order_acq_rel) == 1) {
        std::lock_guard<std::mutex> lock(s->mutex);
        s->done.notify_one();
      }
    }
  }

  void run(std::size_t n_tasks, JobFn fn, void* ctx) noexcept {
    if (n_tasks == 0) return;
    State* s = state_.get();
    const int n_part = threads();
    if (n_part == 1 || n_tasks == 1) {
      fn(ctx, 0, n_tasks);
      return;
    }
    std::lock_guard<std::mutex> serial(s->dispatch);
    {
      std::lock_guard<std::mutex> lock(s->mutex);
      s->fn = fn;
      s->ctx = ctx;
      s->n_tasks = n_tasks;
      s->n_active = n_tasks < to_size(n_part) ? static_cast<int>(n_tasks) : n_part;
      // Every worker checks in, even the idle ones, so a job's state is never overwritten while
      // a slow worker is still reading it.
      s->remaining.store(n_part - 1, std::memory_order_relaxed);
#if ADAPT3R_THREAD_POOL_PLACEMENT
      if (s->placement) s->caller_cpu = sched_getcpu();
#endif
      s->generation.fetch_add(1, std::memory_order_release);
    }
    s->wake.notify_all();
    run_share(s, 0);
    for (int i = 0; s->remaining.load(std::memory_order_acquire) != 0 && i < spin_pauses; ++i) {
      detail::cpu_relax();
    }
    const auto deadline = std::chrono::steady_clock::now() + spin_time;
    while (s->remaining.load(std::memory_order_acquire) != 0 &&
           std::chrono::steady_clock::now() < deadline) {
      std::this_thread::yield();
    }
    if (s->remaining.load(std::memory_order_acquire) != 0) {
      std::unique_lock<std::mutex> lock(s->mutex);
      s->done.wait(lock, [&] { return s->remaining.load(std::memory_order_acquire) == 0; });
    }
  }

  void shutdown() noexcept {
    if (!state_) return;
    {
      std::lock_guard<std::mutex> lock(state_->mutex);
      state_->stop = true;
    }
    state_->wake.notify_all();
    for (int w = 0; w < n_workers_; ++w) {
      if (workers_[to_size(w)].joinable()) workers_[to_size(w)].join();
    }
    workers_.reset();
    n_workers_ = 0;
  }

  std::unique_ptr<State> state_;
  std::unique_ptr<std::thread[]> workers_;
  int n_workers_ = 0;
};

}  // namespace adapt3r
