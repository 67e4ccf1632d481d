// SPDX-License-Identifier: MIT
// ThreadPool dispatch cost: one parallel_for of trivial tasks, back to back (what every
// threaded GEMM pays once), for 1 (inline), 2 and 3 participants.
#include <benchmark/benchmark.h>

#include <atomic>
#include <cstddef>

#include "adapt3r/compute/thread_pool.hpp"

namespace {

void BM_parallel_for_dispatch(benchmark::State& state) {
  adapt3r::ThreadPool pool(static_cast<int>(state.range(0)));
  std::atomic<std::size_t> sink{0};
  for (auto _ : state) {
    pool.parallel_for(static_cast<std::size_t>(pool.threads()), [&](std::size_t b, std::size_t e) {
      sink.fetch_add(e - b, std::memory_order_relaxed);
    });
  }
  benchmark::DoNotOptimize(sink.load());
  state.counters["threads"] = pool.threads();
}

}  // namespace

BENCHMARK(BM_parallel_for_dispatch)
    ->Arg(1)
    ->Arg(2)
    ->Arg(3)
    ->UseRealTime()
    ->Unit(benchmark::kMicrosecond);
