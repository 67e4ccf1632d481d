// SPDX-License-Identifier: MIT
// TemporalAggregator (uniform mean of overlapping chunk predictions) and ActionQueue (no aggregation).
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstring>
#include <vector>

#include "adapt3r/compute/workspace.hpp"
#include "adapt3r/config.hpp"
#include "adapt3r/core/index.hpp"
#include "adapt3r/core/span.hpp"
#include "adapt3r/core/status.hpp"

namespace adapt3r::policy {

/// The authors' temporal aggregation (`ChunkPolicy._get_action_agg`, heads.md §1.3), batch 1.
///
/// Each env step pushes the chunk P_t [C, A] predicted at that step; the action for the step is
///
///     a_t = (1/m) · Σ_{i=0}^{m-1} P_{t-i}[i],   m = min(pushes since reset, C)
///
/// a plain mean (no exponential weights) of every still-valid prediction for step t. As the
/// reference, the sum runs in double from the newest prediction (i = 0) to the oldest, over all C
/// history rows (rows past m contribute +0.0, so signed zeros come out as numpy's), is divided by
/// m in double and rounded to Scalar once. History is limited to the last C chunks.
///
/// Memory: C·C·A doubles, owned or carved from a workspace's block at
/// construction; push/current never allocate.
template <class Scalar>
class TemporalAggregator {
 public:
  using Index = std::ptrdiff_t;

  /// Owns its history (a std::vector, allocated here). @pre chunk_size >= 1, action_dim >= 1
  TemporalAggregator(Index chunk_size, Index action_dim)
      : C_(chunk_size), A_(action_dim), owned_(history_count(chunk_size, action_dim)) {
    ADAPT3R_ASSERT(chunk_size >= 1 && action_dim >= 1,
                   "TemporalAggregator: chunk_size and action_dim must be >= 1");
    history_ = Span<double>(owned_.data(), owned_.size());
  }
  /// Carves its history from `layout` (a workspace's block, or a measuring pass).
  TemporalAggregator(Index chunk_size, Index action_dim, BufferLayout& layout) noexcept
      : C_(chunk_size),
        A_(action_dim),
        history_(layout.take<double>(history_count(chunk_size, action_dim))) {
    ADAPT3R_ASSERT(chunk_size >= 1 && action_dim >= 1,
                   "TemporalAggregator: chunk_size and action_dim must be >= 1");
  }
  TemporalAggregator(TemporalAggregator&&) noexcept = default;
  TemporalAggregator& operator=(TemporalAggregator&&) noexcept = default;
  TemporalAggregator(const TemporalAggregator&) = delete;  // the copy would share the history
  TemporalAggregator& operator=(const TemporalAggregator&) = delete;

  [[nodiscard]] Index chunk_size() const noexcept { return C_; }
  [[nodiscard]] Index action_dim() const noexcept { return A_; }
  /// Number of chunks the current action averages (0 right after reset()).
  [[nodiscard]] Index valid() const noexcept { return n_; }

  /// Forgets every prediction (the reference's policy.reset() at episode start).
  void reset() noexcept {
    n_ = 0;
    newest_ = 0;
  }

  /// Adds the chunk predicted this step (chunk [C·A] row-major, already un-normalised).
  /// @return ok, or non_finite_input if the chunk holds NaN/inf: it is then not added and the
  ///         state is unchanged (the reference would carry the NaN for C steps).
  [[nodiscard]] Status push(const Scalar* chunk) noexcept {
    ADAPT3R_ASSERT(chunk != nullptr, "TemporalAggregator::push: null chunk");
    const std::size_t n = to_size(C_ * A_);
    for (std::size_t i = 0; i < n; ++i)
      if (!std::isfinite(chunk[i])) return Status::non_finite_input;
    newest_ = n_ == 0 ? 0 : (newest_ + 1) % C_;
    double* row = history_.data() + to_size(newest_) * n;
    for (std::size_t i = 0; i < n; ++i) row[i] = static_cast<double>(chunk[i]);
    if (n_ < C_) ++n_;
    return Status::ok;
  }

  /// Writes the aggregated action for the current step into action [A], rounded to Out once
  /// (Scalar; or double, the mean the authors convert absolute rotations from).
  /// @return ok, or invalid_argument if nothing was pushed since reset() (action is zeros).
  template <class Out = Scalar>
  [[nodiscard]] Status current(Out* action) const noexcept {
    ADAPT3R_ASSERT(action != nullptr, "TemporalAggregator::current: null output");
    if (n_ == 0) {
      std::fill_n(action, to_size(A_), Out(0));
      return Status::invalid_argument;
    }
    const std::size_t n = to_size(C_ * A_);
    for (Index a = 0; a < A_; ++a) {
      double sum = 0;
      for (Index i = 0; i < C_; ++i) {
        // Row i of the reference's history: the chunk pushed i steps ago, entry i (or +0.0).
        const Index slot = (newest_ - i + C_) % C_;
        const double v = i < n_ ? history_[to_size(slot) * n + to_size(i * A_ + a)] : 0.0;
        sum = i == 0 ? v : sum + v;
      }
      action[a] = static_cast<Out>(sum / static_cast<double>(n_));
    }
    return Status::ok;
  }

  /// push(chunk), then current(action): one env step of the reference.
  [[nodiscard]] Status step(const Scalar* chunk, Scalar* action) noexcept {
    const Status s = push(chunk);
    const Status c = current(action);
    return s != Status::ok ? s : c;
  }

 private:
  static std::size_t history_count(Index C, Index A) noexcept {
    return C >= 1 && A >= 1 ? to_size(C * C * A) : 0;
  }

  Index C_, A_;
  Index n_ = 0;                // valid history rows, min(pushes since reset, C)
  Index newest_ = 0;           // ring slot of the newest chunk
  std::vector<double> owned_;  // the history, when the aggregator owns it
  Span<double> history_;       // C ring slots of C·A values
};

/// The authors' no-aggregation path (`ChunkPolicy._get_action_no_agg`, heads.md §1.4), batch 1:
/// when the queue is empty the model is queried and the first min(action_horizon, C) actions of
/// its chunk are queued; every step pops the front one.
///
/// Memory: action_horizon·A values, owned or carved from a workspace's block at construction;
/// refill/pop never allocate.
template <class Scalar>
class ActionQueue {
 public:
  using Index = std::ptrdiff_t;

  /// Owns its actions (a std::vector, allocated here). @pre action_horizon >= 1, action_dim >= 1
  ActionQueue(Index action_horizon, Index action_dim)
      : H_(action_horizon), A_(action_dim), owned_(actions_count(action_horizon, action_dim)) {
    ADAPT3R_ASSERT(action_horizon >= 1 && action_dim >= 1,
                   "ActionQueue: action_horizon and action_dim must be >= 1");
    actions_ = Span<Scalar>(owned_.data(), owned_.size());
  }
  /// Carves its actions from `layout` (a workspace's block, or a measuring pass).
  ActionQueue(Index action_horizon, Index action_dim, BufferLayout& layout) noexcept
      : H_(action_horizon),
        A_(action_dim),
        actions_(layout.take<Scalar>(actions_count(action_horizon, action_dim))) {
    ADAPT3R_ASSERT(action_horizon >= 1 && action_dim >= 1,
                   "ActionQueue: action_horizon and action_dim must be >= 1");
  }
  ActionQueue(ActionQueue&&) noexcept = default;
  ActionQueue& operator=(ActionQueue&&) noexcept = default;
  ActionQueue(const ActionQueue&) = delete;  // the copy would share the actions
  ActionQueue& operator=(const ActionQueue&) = delete;

  [[nodiscard]] Index action_horizon() const noexcept { return H_; }
  /// True when the model must be queried before the next pop().
  [[nodiscard]] bool empty() const noexcept { return next_ >= size_; }
  [[nodiscard]] Index size() const noexcept { return size_ - next_; }

  /// Empties the queue (episode start).
  void reset() noexcept { next_ = size_ = 0; }

  /// Queues the first min(action_horizon, chunk_size) actions of chunk [chunk_size·A].
  /// @return ok, or non_finite_input if those actions hold NaN/inf (nothing is queued).
  /// @pre empty() (the reference only queries the model then)
  [[nodiscard]] Status refill(const Scalar* chunk, Index chunk_size) noexcept {
    ADAPT3R_ASSERT(chunk != nullptr && chunk_size >= 1, "ActionQueue::refill: bad chunk");
    ADAPT3R_ASSERT(empty(), "ActionQueue::refill: queue not empty");
    const Index k = chunk_size < H_ ? chunk_size : H_;
    const std::size_t n = to_size(k * A_);
    for (std::size_t i = 0; i < n; ++i)
      if (!std::isfinite(chunk[i])) return Status::non_finite_input;
    std::memcpy(actions_.data(), chunk, n * sizeof(Scalar));
    next_ = 0;
    size_ = k;
    return Status::ok;
  }

  /// Pops the front action into action [A].
  /// @return ok, or invalid_argument if the queue is empty (action is zeros).
  [[nodiscard]] Status pop(Scalar* action) noexcept {
    ADAPT3R_ASSERT(action != nullptr, "ActionQueue::pop: null output");
    if (empty()) {
      std::memset(action, 0, to_size(A_) * sizeof(Scalar));
      return Status::invalid_argument;
    }
    std::memcpy(action, actions_.data() + to_size(next_ * A_), to_size(A_) * sizeof(Scalar));
    ++next_;
    return Status::ok;
  }

 private:
  static std::size_t actions_count(Index H, Index A) noexcept {
    return H >= 1 && A >= 1 ? to_size(H * A) : 0;
  }

  Index H_, A_;
  Index next_ = 0, size_ = 0;
  std::vector<Scalar> owned_;  // the actions, when the queue owns them
  Span<Scalar> actions_;
};

}  // namespace adapt3r::policy
