// SPDX-License-Identifier: MIT
// RoundExchange: how the participants of a multi-threaded FPS share each pass's maxima.
#pragma once

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <thread>

#include "adapt3r/compute/thread_pool.hpp"

namespace adapt3r::sampling::detail {

/// Per-round publication of one Value per participant, by polling. Participant q publishes its
/// round-r value into its own cache line for that round's parity (value first, then the round
/// count with release); a reader of round r polls that line until the count passes r, then reads
/// the value from the same line (acquire): one cache-line transfer per peer and round (two when
/// the value does not fit beside the count, as the sampler's does not in double), where a
/// shared barrier counter plus separate slots took three (measured ~0.3 µs per round,
/// docs/sampling.md). q rewrites a line two rounds later, and it can only reach that round after
/// every peer published the round between, i.e. after every peer finished reading this one.
///
/// Every participant must be running at the same time (a ThreadPool job's participants are).
/// A waiter yields its core after kSpinsBeforeYield polls (about 20 µs), so an oversubscribed
/// machine still progresses, and read() reports that it stalled: with a peer off its core a
/// round costs a scheduler time slice, so after a few such rounds the sampler finishes on one
/// thread. (A pool worker woken from its condition variable often starts on the caller's core;
/// the first rounds then stall until the scheduler moves it, hence a count, not the first.)
/// Allocation-free; the object lives on the stack of the call that owns the job.
template <class Value, int MaxParticipants>
class RoundExchange {
 public:
  static constexpr int kSpinsBeforeYield = 1024;

  /// Publishes participant q's value of round r (rounds count from 0 for every participant).
  void publish(int q, std::uint64_t r, const Value& value) noexcept {
    Line& line = lines_[q][r & 1u];
    line.value = value;
    line.published.store(r + 1, std::memory_order_release);
  }

  /// Participant q's value of round r, once published; `stalled` is set if the wait yielded.
  [[nodiscard]] Value read(int q, std::uint64_t r, bool& stalled) const noexcept {
    const Line& line = lines_[q][r & 1u];
    for (int spins = 0; line.published.load(std::memory_order_acquire) <= r;) {
      adapt3r::detail::cpu_relax();
      if (spins < kSpinsBeforeYield) {
        ++spins;
      } else {
        stalled = true;
        std::this_thread::yield();
      }
    }
    return line.value;
  }

 private:
  struct alignas(64) Line {
    std::atomic<std::uint64_t> published{0};
    Value value;
  };
  static_assert(sizeof(Line) % 64 == 0, "RoundExchange: lines of their own");
  Line lines_[MaxParticipants][2];
};

}  // namespace adapt3r::sampling::detail
