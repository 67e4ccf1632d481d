// SPDX-License-Identifier: MIT
// sample_batch: farthest point sampling of several independent clouds, optionally in parallel.
//
// Usage, with the project's thread pool (any type with `for_each_task(n, fn)` works):
//
//     // clouds: std::vector<PointsView<float>>
//     std::vector<FarthestPointSampler<float>> samplers;           // one per parallel task
//     for (int t = 0; t < 2; ++t) samplers.emplace_back(2048, 30);
//     adapt3r::ThreadPool pool(2);                                 // compute/thread_pool.hpp
//     std::vector<std::int64_t> idx(clouds.size() * 512);
//     std::vector<FpsResult> res(clouds.size());
//     const adapt3r::Status s = sample_batch(
//         adapt3r::Span<FarthestPointSampler<float>>(samplers),
//         adapt3r::Span<const PointsView<float>>(clouds), 512, adapt3r::Span<std::int64_t>(idx),
//         adapt3r::Span<FpsResult>(res), FpsOptions{}, pool);
//
// (tests/sampling/test_farthest_point_sampler.cpp compiles this snippet.)
//
// Without an executor argument the clouds run one after the other on the calling thread with
// samplers[0]: this header itself never creates a thread, so single-threaded builds need none.
#pragma once

#include <cstddef>
#include <cstdint>

#include "adapt3r/core/index.hpp"
#include "adapt3r/core/span.hpp"
#include "adapt3r/core/status.hpp"
#include "adapt3r/sampling/farthest_point_sampler.hpp"

namespace adapt3r::sampling {

/// Runs every task inline, in order: the default executor of sample_batch.
struct InlineExecutor {
  template <class Fn>
  void for_each_task(std::size_t n_tasks, Fn&& fn) const noexcept {
    for (std::size_t t = 0; t < n_tasks; ++t) fn(t);
  }
};

/// Samples `count` points from each of `clouds` into out_indices[c * count, (c + 1) * count) and
/// writes each cloud's FpsResult to results[c]. The clouds are split into samplers.size()
/// contiguous groups, one task per group, each task using its own sampler, so any executor that
/// runs each task exactly once gives the same output as the inline one.
///
/// Returns Status::invalid_argument (writing nothing) if samplers is empty or an output span is
/// too small; otherwise the first non-ok status among the clouds, or ok.
/// Allocation-free if the executor's for_each_task is (adapt3r::ThreadPool's is).
/// @param executor an object with `for_each_task(std::size_t n, Fn fn)` calling fn(t) for every
///        t in [0, n), each exactly once, possibly concurrently, and returning when all are done.
template <class Scalar, class Metric, class Executor = InlineExecutor>
[[nodiscard]] Status sample_batch(Span<FarthestPointSampler<Scalar, Metric>> samplers,
                                  Span<const PointsView<Scalar>> clouds, std::ptrdiff_t count,
                                  Span<std::int64_t> out_indices, Span<FpsResult> results,
                                  const FpsOptions& options = {},
                                  Executor&& executor = Executor{}) noexcept {
  const std::size_t n_clouds = clouds.size();
  if (samplers.empty() || count < 0 || results.size() < n_clouds ||
      out_indices.size() < n_clouds * to_size(count)) {
    return Status::invalid_argument;
  }
  const std::size_t n_tasks = samplers.size() < n_clouds ? samplers.size() : n_clouds;
  const auto per_cloud = to_size(count);
  executor.for_each_task(n_tasks, [&](std::size_t t) noexcept {
    FarthestPointSampler<Scalar, Metric>& fps = samplers[t];
    for (std::size_t c = n_clouds * t / n_tasks; c < n_clouds * (t + 1) / n_tasks; ++c) {
      results[c] =
          fps.sample(clouds[c], count, out_indices.subspan(c * per_cloud, per_cloud), options);
    }
  });
  for (std::size_t c = 0; c < n_clouds; ++c) {
    if (!results[c].ok()) return results[c].status;
  }
  return Status::ok;
}

}  // namespace adapt3r::sampling
