// SPDX-License-Identifier: MIT
// ThreadPool: static partition, inline single-thread mode, reuse across many dispatches.
#include <doctest/doctest.h>

#include <atomic>
#include <cstddef>
#include <thread>
#include <vector>

#include "adapt3r/compute/thread_pool.hpp"

using adapt3r::ThreadPool;

TEST_CASE("thread_pool: a one-thread pool runs the job inline on the caller") {
  ThreadPool pool(1);
  CHECK(pool.threads() == 1);
  const auto caller = std::this_thread::get_id();
  std::vector<std::thread::id> seen(10);
  pool.for_each_task(10, [&](std::size_t t) { seen[t] = std::this_thread::get_id(); });
  for (const auto& id : seen) CHECK((id == caller));
}

TEST_CASE("thread_pool: every task runs exactly once, for any thread and task count") {
  for (int threads = 1; threads <= 4; ++threads) {
    ThreadPool pool(threads);
    CHECK(pool.threads() == threads);
    for (std::size_t n : {0u, 1u, 2u, 3u, 5u, 64u, 1001u}) {
      CAPTURE(threads);
      CAPTURE(n);
      std::vector<std::atomic<int>> hits(n);
      for (auto& h : hits) h = 0;
      pool.for_each_task(n, [&](std::size_t t) { hits[t].fetch_add(1); });
      for (std::size_t t = 0; t < n; ++t) CHECK(hits[t].load() == 1);
    }
  }
}

TEST_CASE("thread_pool: ranges follow the documented static partition") {
  ThreadPool pool(3);
  std::vector<std::pair<std::size_t, std::size_t>> ranges(3, {0, 0});
  std::atomic<int> calls{0};
  pool.parallel_for(10, [&](std::size_t b, std::size_t e) {
    // Participant p owns [10p/3, 10(p+1)/3): recover p from the start.
    for (std::size_t p = 0; p < 3; ++p) {
      if (ThreadPool::partition(10, 3, p).first == b) ranges[p] = {b, e};
    }
    calls.fetch_add(1);
  });
  CHECK(calls.load() == 3);
  CHECK(ranges[0].first == 0);
  CHECK(ranges[0].second == 3);
  CHECK(ranges[1].first == 3);
  CHECK(ranges[1].second == 6);
  CHECK(ranges[2].first == 6);
  CHECK(ranges[2].second == 10);
}

TEST_CASE("thread_pool: work really runs on several threads when the pool has them") {
  ThreadPool pool(2);
  std::vector<std::thread::id> seen(2);
  pool.for_each_task(2, [&](std::size_t t) { seen[t] = std::this_thread::get_id(); });
  CHECK((seen[0] == std::this_thread::get_id()));
  CHECK((seen[1] != seen[0]));
}

TEST_CASE("thread_pool: thousands of back-to-back dispatches complete (no lost wake-up)") {
  ThreadPool pool(3);
  std::atomic<long> sum{0};
  for (int i = 0; i < 5000; ++i) {
    pool.for_each_task(3, [&](std::size_t t) { sum.fetch_add(static_cast<long>(t) + 1); });
  }
  CHECK(sum.load() == 5000L * 6);
}

TEST_CASE(
    "thread_pool: a moved-from pool runs jobs inline and the moved-to pool keeps its threads") {
  ThreadPool a(2);
  ThreadPool b(std::move(a));
  CHECK(b.threads() == 2);
  CHECK(a.threads() == 1);  // NOLINT(bugprone-use-after-move): documented moved-from state
  int ran = 0;
  a.for_each_task(1, [&](std::size_t) { ++ran; });
  CHECK(ran == 1);
}
