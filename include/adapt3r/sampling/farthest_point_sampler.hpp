// SPDX-License-Identifier: MIT
// FarthestPointSampler: exact, allocation-free farthest point sampling over any metric.
//
// Usage (the reference's `feat` mode: FPS on the first 30 of 60 feature channels):
//
//     using namespace adapt3r::sampling;
//     FarthestPointSampler<float, SquaredL2> fps(/*max_points=*/2048, /*max_dims=*/30);  // allocates
//     std::array<std::int64_t, 512> idx;
//     // features: const float*, row-major [2048, 60]; the view takes its first 30 columns, no copy.
//     const FpsResult r = fps.sample(PointsView<float>(features, 2048, 30, 60), 512,
//                                    adapt3r::Span<std::int64_t>(idx.data(), idx.size()));
//     if (!r.ok()) { /* only bad arguments, see FpsResult */ }
//
// (tests/sampling/test_farthest_point_sampler.cpp compiles this snippet.)
//
// Semantics (defaults = DGL's CPU kernel `farthest_point_sampler`, reference/encoder.md §6.2):
//  * idx[0] = start_index (0), or the given seed indices in order.
//  * dist[j] = min over selected s of metric(point_j, point_s); the first selected point assigns
//    dist (so a NaN distance sticks), later ones replace it only when `dist[j] > d` (strict).
//    For SquaredL2, d is summed over columns in ascending order in Scalar precision with no fused
//    multiply-add, whatever the compiler flags: the indices are those of DGL's CPU loop built
//    without FMA (DGL's own build flags are unverified, reference/encoder.md §6.2).
//  * idx[i + 1] = argmax_j dist[j], strict `>` from -1 scanning j upwards: the lowest index wins
//    ties (TieRule). Selected points are not excluded: their dist is simply 0.
//  * When only zero distances remain (fewer distinct points than requested), DGL keeps returning
//    the lowest index at distance 0, which is index 0 in the reference (Exhaustion::repeat).
//    FpsResult::distinct_found says how many samples were taken before that.
//  * Rows whose distances are NaN are never selected (NaN compares false), as in DGL; a NaN start
//    row makes every distance NaN, and index 0 then repeats as in DGL. NonFinite::exclude drops
//    rows with a NaN/inf coordinate instead, NonFinite::reject refuses the cloud.
//
// Paths (FpsPath, chosen by `automatic` from the metric, dimension and size; all exact):
//  * brute_force — separable metrics (SquaredL2, SquaredL2Prefix, L1, ...): the cloud is copied
//    once per call into a blocked workspace (blocks of 64-128 points, column by column), then one
//    fused pass per sample updates the distances and takes their maximum, vectorised across
//    points by the compiler, and the blocks' maxima say where the maximum is. With look-ahead
//    (FpsOptions::look_ahead; automatic for wide clouds out of L1) a pass also applies a guess at
//    the next sample, the runner-up, which holds about 96 % of the time and then saves the next
//    pass. Given a ThreadPool, the points are split into contiguous block ranges, one per
//    participant, which exchange their maxima after each pass and combine them in participant
//    order, so the indices are the one-thread ones exactly.
//  * pruned — separable metrics at D <= 4 (automatic from 2048 points): a grid split into
//    buckets with bounding boxes; a bucket whose largest distance cannot shrink (its box lower
//    bound, computed in the same arithmetic, is >= that distance) is skipped. Indices identical
//    to brute_force (detail/fps_buckets.hpp).
//  * generic — any metric functor (e.g. CosineDistance), a row-by-row scalar loop.
//
// Allocation, errors, threads: the constructor allocates the workspace for at most `max_points`
// rows of at most `max_dims` used columns; sample() never allocates and never throws, and
// reports bad arguments as Status::invalid_argument (writing pad values). One sampler per
// thread: sample() mutates the workspace. sample(..., pool) runs one cloud on up to
// kMaxParticipants of the pool's threads (brute force with the lowest- or highest-index rule, and
// at least kParallelMinWork coordinates; everything else runs on the caller); it must not be
// called from inside a job of that pool. See fps_batch.hpp for several clouds on several threads.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <type_traits>
#include <utility>

#include "adapt3r/compute/thread_pool.hpp"
#include "adapt3r/compute/workspace.hpp"
#include "adapt3r/config.hpp"
#include "adapt3r/core/index.hpp"
#include "adapt3r/core/span.hpp"
#include "adapt3r/core/status.hpp"
#include "adapt3r/sampling/detail/fps_buckets.hpp"
#include "adapt3r/sampling/detail/fps_exchange.hpp"
#include "adapt3r/sampling/detail/fps_kernels.hpp"
#include "adapt3r/sampling/metrics.hpp"
#include "adapt3r/sampling/point_view.hpp"

namespace adapt3r::sampling {

/// Which of several points at the same maximal distance is selected.
enum class TieRule : std::uint8_t {
  lowest_index,   ///< DGL CPU (default): strict `>` scan, the smallest index wins
  highest_index,  ///< `>=` scan, the largest index wins (fpsample >= 1.0.1)
  cuda_blocks,    ///< DGL CUDA: the smallest (index mod cuda_threads) wins, then the smallest index
};

/// What fills the output once every remaining distance is 0 (or no point is selectable).
enum class Exhaustion : std::uint8_t {
  repeat,  ///< DGL: keep going; the argmax then always returns the same point (index 0 in the
           ///< reference). If no point has a usable distance at all, index 0 as DGL does, or
           ///< the first sample when index 0 is excluded.
  pad,     ///< fill the remaining outputs with FpsOptions::pad_value (pytorch3d uses -1)
  stop,    ///< stop: only FpsResult::written entries are written, the rest are left untouched
};

/// How rows with a NaN or infinite coordinate (among the metric's columns) are treated.
enum class NonFinite : std::uint8_t {
  as_dgl,   ///< no check: IEEE arithmetic decides, so NaN rows are never picked (DGL)
  exclude,  ///< such rows are treated as excluded (never selected)
  reject,   ///< sample() returns Status::non_finite_input and writes pad values
};

/// Implementation choice; every path returns the same indices where it applies.
enum class FpsPath : std::uint8_t { automatic, brute_force, pruned, generic };

/// Whether the brute-force path applies a guess at the next sample in the same pass as the
/// current one (FarthestPointSampler::kLookAheadMinBytes). Only the speed depends on it.
enum class LookAhead : std::uint8_t {
  automatic,  ///< from kLookAheadMinDims columns taking kLookAheadMinBytes, with scan rules
  always,     ///< with the lowest- and highest-index rules (cuda_blocks never looks ahead)
  never,
};

/// Options of FarthestPointSampler::sample. The defaults reproduce DGL's CPU kernel.
struct FpsOptions {
  /// First sample (ignored when `seeds` is non-empty). @pre 0 <= start_index < N
  std::ptrdiff_t start_index = 0;
  /// Optional set of initial samples, output first and in this order; the sampling continues
  /// from their combined distance field. They count as distinct. @pre seeds.size() <= count
  Span<const std::int64_t> seeds{};
  TieRule tie_rule = TieRule::lowest_index;
  /// Threads per block of DGL's CUDA kernel (TieRule::cuda_blocks only).
  std::ptrdiff_t cuda_threads = 1024;
  Exhaustion on_exhausted = Exhaustion::repeat;
  /// Index written for padding (Exhaustion::pad) and for every output on a failed call.
  std::int64_t pad_value = -1;
  /// Optional per-point flags, empty or exactly N long: nonzero = never select this point. The
  /// reference does not exclude its zeroed (cropped) points, hence off by default. Start and
  /// seed points must not be excluded.
  Span<const std::uint8_t> exclude{};
  NonFinite non_finite = NonFinite::as_dgl;
  FpsPath path = FpsPath::automatic;
  /// Brute-force path tuning: one sample per pass, or the next one guessed in the same pass.
  LookAhead look_ahead = LookAhead::automatic;
  /// Pruned path tuning: grid cells of about this many points (at least 16) ...
  std::ptrdiff_t bucket_target = 128;
  /// ... and cells above this many points are split again. Indices never depend on either.
  std::ptrdiff_t bucket_max = 384;
};

/// Optional outputs of FarthestPointSampler::sample; leave a span empty to skip it.
template <class Scalar>
struct FpsOutputs {
  /// count entries: the distance of each selected point to the samples before it at the moment
  /// it was selected (its "radius", torch_cluster #84). +inf for the start and the seeds, 0 for
  /// repeated or padded entries.
  Span<Scalar> radii{};
  /// N entries: each point's final distance to the selected set; -1 for points that can never
  /// be selected (excluded, or a NaN distance).
  Span<Scalar> distances{};
};

/// Outcome of FarthestPointSampler::sample.
struct [[nodiscard]] FpsResult {
  /// ok; invalid_argument (sizes, start/seed index, capacity or a path that cannot serve the
  /// options); non_finite_input (NonFinite::reject); too_few_points (N == 0 and count > 0).
  /// On any non-ok status every output index is pad_value.
  Status status = Status::ok;
  /// Samples taken before the distances ran out (start and seeds included); == count when the
  /// cloud has enough distinct points.
  std::ptrdiff_t distinct_found = 0;
  /// Output entries written: count, or distinct_found with Exhaustion::stop.
  std::ptrdiff_t written = 0;
  /// The path that ran (never automatic on success).
  FpsPath path = FpsPath::automatic;
  /// Threads that ran the sampling loop: 1, or the participants of sample(..., pool).
  int threads = 1;
  /// Passes over the points (the pruned path: over its buckets): one per applied sample, fewer
  /// when the brute-force look-ahead's guesses held (FpsOptions::look_ahead).
  std::ptrdiff_t passes = 0;
  [[nodiscard]] bool ok() const noexcept { return status == Status::ok; }
};

/// Farthest point sampling with a reusable workspace. `Metric` is one of metrics.hpp or a user
/// functor meeting the contract documented there. Not thread-safe: use one sampler per thread.
template <class Scalar, class Metric = SquaredL2>
class FarthestPointSampler {
  static_assert(std::is_floating_point_v<Scalar>,
                "adapt3r::sampling::FarthestPointSampler: Scalar must be float or double");
  static_assert(
      std::is_nothrow_invocable_r_v<Scalar, const Metric&, RowView<Scalar>, RowView<Scalar>>,
      "adapt3r::sampling::FarthestPointSampler: Metric must provide `Scalar "
      "operator()(RowView<Scalar>, RowView<Scalar>) const noexcept`");

 public:
  static constexpr bool kSeparable = is_separable_metric_v<Metric>;
  /// The pruned path serves up to this many columns; automatic picks it for separable metrics
  /// at up to this many columns ...
  static constexpr std::ptrdiff_t kPrunedMaxDims = 4;
  /// ... and at least this many points (measured crossover on uniform, clustered, planar and
  /// zero-masked clouds, bench/RESULTS.md; below it brute force is as fast or faster).
  static constexpr std::ptrdiff_t kPrunedMinPoints = 2048;
  /// sample(..., pool) uses at most this many of the pool's threads ...
  static constexpr int kMaxParticipants = 4;
  /// ... and only for clouds of at least this many points × columns: below it, a round's
  /// exchange (~0.3 µs) costs more than the split saves (2048 × 30 takes ~1.3 µs a sample).
  static constexpr std::ptrdiff_t kParallelMinWork = 16384;
  /// ... and finishes on one thread once a participant has stalled (waited beyond a spin) in
  /// this many rounds, which is what an oversubscribed machine does to every round.
  static constexpr int kStallsBeforeOneThread = 8;
  /// LookAhead::automatic: the brute-force path applies a guess at the next sample in the same
  /// pass (docs/sampling.md) for clouds of at least this many columns ...
  static constexpr std::ptrdiff_t kLookAheadMinDims = 16;
  /// ... whose used columns take at least this many bytes. There a pass out of L1 waits on the
  /// stream, which the second sample's arithmetic fills: 2048 x 30 floats 0.83 -> 0.68 ms, 4096 x
  /// 16 0.92 -> 0.82, 8192 x 30 4.2 -> 3.1. With fewer columns the work per point is too small
  /// for the guesses to pay (2048 x 8 double 0.50 -> 0.54 ms, 6000 x 3 0.41 -> 0.49), and from L1
  /// the pass is arithmetic-bound already (512 x 16: 0.13 -> 0.15). One thread, one AVX-512
  /// machine; indices never depend on it.
  static constexpr std::size_t kLookAheadMinBytes = 64 * 1024;

  /// A sampler for clouds of up to `max_points` rows with up to `max_dims` columns used by the
  /// metric, owning its buffers (one block of workspace_size(max_points, max_dims)). Never
  /// throws: if the block cannot be allocated, max_points() is 0 and sample() refuses every
  /// non-empty cloud (invalid_argument).
  explicit FarthestPointSampler(std::ptrdiff_t max_points, std::ptrdiff_t max_dims,
                                Metric metric = Metric{}) noexcept
      : metric_(std::move(metric)) {
    const auto mp = max_points < 0 ? 0 : max_points, md = max_dims < 0 ? 0 : max_dims;
    auto block = Workspace::create(workspace_size(mp, md).bytes());
    if (!block) return;
    owned_ = std::move(block.value());
    BufferLayout layout(owned_.memory());
    carve(layout, mp, md);
  }

  /// The same sampler with its buffers carved from `layout` (a workspace's block, or a
  /// measuring pass): allocates nothing.
  FarthestPointSampler(std::ptrdiff_t max_points, std::ptrdiff_t max_dims, BufferLayout& layout,
                       Metric metric = Metric{}) noexcept
      : metric_(std::move(metric)) {
    carve(layout, max_points < 0 ? 0 : max_points, max_dims < 0 ? 0 : max_dims);
  }

  FarthestPointSampler() noexcept = default;

  /// The memory a sampler for `max_points` × `max_dims` uses (exact).
  [[nodiscard]] static WorkspaceSize workspace_size(std::ptrdiff_t max_points,
                                                    std::ptrdiff_t max_dims) noexcept {
    BufferLayout measure;
    FarthestPointSampler s(max_points, max_dims, measure);
    return measure.size();
  }

  [[nodiscard]] std::ptrdiff_t max_points() const noexcept { return max_points_; }
  [[nodiscard]] std::ptrdiff_t max_dims() const noexcept { return max_dims_; }
  [[nodiscard]] const Metric& metric() const noexcept { return metric_; }

  /// Selects `count` points of `points` by farthest point sampling and writes their row indices
  /// to out_indices[0, count). See the header comment for the exact semantics.
  /// @param points rows = points; the metric sees RowViews of them.
  /// @param count samples wanted; may exceed N (the extra entries follow `on_exhausted`).
  /// @param out_indices at least `count` entries.
  /// @param pool optional: the brute-force path splits the cloud over its threads (header
  ///        comment); the indices, radii and distances do not depend on it.
  FpsResult sample(PointsView<Scalar> points, std::ptrdiff_t count, Span<std::int64_t> out_indices,
                   const FpsOptions& options = {}, FpsOutputs<Scalar> outputs = {},
                   ThreadPool* pool = nullptr) noexcept {
    FpsResult result;
    const std::ptrdiff_t n = points.rows();
    const auto fail = [&](Status s) noexcept {
      const std::size_t m = std::min(out_indices.size(), to_size(count < 0 ? 0 : count));
      for (std::size_t i = 0; i < m; ++i) out_indices[i] = options.pad_value;
      result.status = s;
      result.distinct_found = 0;
      result.written = static_cast<std::ptrdiff_t>(m);
      return result;
    };
    if (count < 0 || out_indices.size() < to_size(count) || n < 0 || n > max_points_ ||
        points.cols() < 0) {
      return fail(Status::invalid_argument);
    }
    if (count == 0) return result;
    if (n == 0) return fail(Status::too_few_points);
    if (!options.exclude.empty() && options.exclude.size() != to_size(n)) {
      return fail(Status::invalid_argument);
    }
    if (!outputs.radii.empty() && outputs.radii.size() < to_size(count)) {
      return fail(Status::invalid_argument);
    }
    if (!outputs.distances.empty() && outputs.distances.size() < to_size(n)) {
      return fail(Status::invalid_argument);
    }
    if (options.tie_rule == TieRule::cuda_blocks && options.cuda_threads <= 0) {
      return fail(Status::invalid_argument);
    }

    std::ptrdiff_t dims = points.cols();
    if constexpr (kSeparable) dims = metric_.columns(points.cols());
    if (dims < 0 || dims > points.cols()) return fail(Status::invalid_argument);

    // Initial samples: start or seeds. They must be selectable.
    const std::ptrdiff_t n_initial =
        options.seeds.empty() ? 1 : static_cast<std::ptrdiff_t>(options.seeds.size());
    if (n_initial > count) return fail(Status::invalid_argument);
    const auto initial = [&](std::ptrdiff_t q) noexcept -> std::ptrdiff_t {
      return options.seeds.empty() ? options.start_index
                                   : static_cast<std::ptrdiff_t>(options.seeds[to_size(q)]);
    };
    for (std::ptrdiff_t q = 0; q < n_initial; ++q) {
      const std::ptrdiff_t s = initial(q);
      if (s < 0 || s >= n) return fail(Status::invalid_argument);
      if (!options.exclude.empty() && options.exclude[to_size(s)] != 0) {
        return fail(Status::invalid_argument);
      }
    }

    // Rows with non-finite coordinates, when the options care.
    const bool check_finite = options.non_finite != NonFinite::as_dgl;
    if (check_finite) {
      for (std::ptrdiff_t j = 0; j < n; ++j) {
        if (row_is_finite(points, j, dims)) continue;
        if (options.non_finite == NonFinite::reject) return fail(Status::non_finite_input);
        for (std::ptrdiff_t q = 0; q < n_initial; ++q) {
          if (initial(q) == j) return fail(Status::invalid_argument);
        }
      }
    }

    // Path selection.
    FpsPath path = options.path;
    if (path == FpsPath::automatic) {
      if (!kSeparable) {
        path = FpsPath::generic;
      } else if (options.tie_rule != TieRule::cuda_blocks && dims <= kPrunedMaxDims &&
                 n >= kPrunedMinPoints) {
        path = FpsPath::pruned;
      } else {
        path = FpsPath::brute_force;
      }
    }
    if (path != FpsPath::generic) {
      if (!kSeparable || dims > max_dims_) return fail(Status::invalid_argument);
      if (path == FpsPath::pruned &&
          (options.tie_rule == TieRule::cuda_blocks || dims > kPrunedMaxDims)) {
        return fail(Status::invalid_argument);
      }
    }
    if constexpr (kSeparable) {
      if (path == FpsPath::pruned) {
        // The pruned path needs finite boxes; as_dgl with non-finite rows falls back, exactly.
        if (!buckets_.build(points, dims, options.exclude, check_finite, options.bucket_target,
                            options.bucket_max)) {
          path = FpsPath::brute_force;
        }
      }
    }
    if (path != FpsPath::pruned) mark_excluded(points, dims, options, check_finite);
    const int participants = parallel_participants(pool, path, n, dims, options);
    if constexpr (kSeparable) {
      // With several participants each fills its own blocks, into its own core's cache.
      if (path == FpsPath::brute_force && participants == 1)
        fill_blocks(points, dims, 0, block_count(n, dims));
    }
    result.path = path;

    // The sampling loop, shared by the paths through `apply(s, first)`; with several
    // participants each runs it (same control flow, same `best`), and only the writer writes.
    const Scalar inf = std::numeric_limits<Scalar>::infinity();
    const auto run_loop = [&](auto&& apply_sample, bool writer) noexcept {
      detail::RangeMax<Scalar> best{Scalar(-1), -1};
      std::ptrdiff_t i = 0;
      for (; i < n_initial; ++i) {
        const std::ptrdiff_t s = initial(i);
        if (writer) {
          out_indices[to_size(i)] = static_cast<std::int64_t>(s);
          if (!outputs.radii.empty()) outputs.radii[to_size(i)] = inf;
        }
        if (i + 1 < count || !outputs.distances.empty()) best = apply_sample(s, i == 0);
      }
      while (i < count) {
        if (best.pos < 0 || !(best.value > Scalar(0))) return LoopEnd{i, best, true};
        if (writer) {
          out_indices[to_size(i)] = static_cast<std::int64_t>(best.pos);
          if (!outputs.radii.empty()) outputs.radii[to_size(i)] = best.value;
        }
        ++i;
        // The last sample only matters for the final distance field.
        if (i < count || !outputs.distances.empty()) best = apply_sample(best.pos, false);
      }
      return LoopEnd{i, best, false};
    };
    LoopEnd end{0, {Scalar(-1), -1}, false};
    result.threads = participants;
    bool brute_loop = false;
    if constexpr (kSeparable) {
      const bool highest = options.tie_rule == TieRule::highest_index;
      if (participants > 1) {
        end = run_parallel(*pool, participants, points, dims, options, n_initial, result.passes,
                           run_loop);
        brute_loop = true;
      } else if (path == FpsPath::brute_force) {
        const bool cuda = options.tie_rule == TieRule::cuda_blocks;
        BruteLoop L = whole_cloud_loop(n, dims, options);
        end = run_loop(
            [&](std::ptrdiff_t s, bool first) noexcept {
              detail::RangeMax<Scalar> best =
                  brute_step(L, points, dims, s, first, highest, n_initial, Alone{});
              if (cuda && best.pos >= 0) best.pos = cuda_pick(best.value, n, options);
              return best;
            },
            true);
        settle(L);
        if (L.cur == 1) std::swap(dist_, dist_alt_);  // the final distances
        result.passes = L.passes;
        brute_loop = true;
      }
    }
    if (!brute_loop) {
      end = run_loop(
          [&](std::ptrdiff_t s, bool first) noexcept {
            ++result.passes;
            return apply(path, points, dims, s, first, options);
          },
          true);
    }
    const detail::RangeMax<Scalar> best = end.best;
    const std::ptrdiff_t i = end.taken;
    const bool exhausted = end.exhausted;
    result.distinct_found = i;
    result.written = count;
    if (exhausted) {
      if (options.on_exhausted == Exhaustion::stop) {
        result.written = i;
      } else {
        std::int64_t fill = options.pad_value;
        if (options.on_exhausted == Exhaustion::repeat) {
          if (best.pos >= 0) {
            fill = static_cast<std::int64_t>(best.pos);
          } else {
            const bool zero_excluded = (!options.exclude.empty() && options.exclude[0] != 0) ||
                                       (check_finite && !row_is_finite(points, 0, dims));
            fill = zero_excluded ? out_indices[0] : 0;
          }
        }
        for (std::ptrdiff_t q = i; q < count; ++q) {
          out_indices[to_size(q)] = fill;
          if (!outputs.radii.empty()) outputs.radii[to_size(q)] = Scalar(0);
        }
      }
    }
    if (!outputs.distances.empty()) write_distances(path, n, outputs.distances);
    return result;
  }

  /// sample() on any Eigen expression with direct access (see view_of): rows are points.
  template <class Derived>
  FpsResult sample(const Eigen::DenseBase<Derived>& points, std::ptrdiff_t count,
                   Span<std::int64_t> out_indices, const FpsOptions& options = {},
                   FpsOutputs<Scalar> outputs = {}, ThreadPool* pool = nullptr) noexcept {
    static_assert(std::is_same_v<typename Derived::Scalar, Scalar>,
                  "adapt3r::sampling::FarthestPointSampler::sample: the matrix Scalar must match");
    return sample(view_of(points), count, out_indices, options, outputs, pool);
  }

 private:
  // Where the sampling loop stopped: samples taken, the last argmax, whether distances ran out.
  struct LoopEnd {
    std::ptrdiff_t taken;
    detail::RangeMax<Scalar> best;
    bool exhausted;
  };

  [[nodiscard]] static bool row_is_finite(const PointsView<Scalar>& p, std::ptrdiff_t j,
                                          std::ptrdiff_t dims) noexcept {
    for (std::ptrdiff_t k = 0; k < dims; ++k) {
      if (!std::isfinite(p(j, k))) return false;
    }
    return true;
  }

  [[nodiscard]] bool selectable(const PointsView<Scalar>& p, std::ptrdiff_t j, std::ptrdiff_t dims,
                                const FpsOptions& o, bool check_finite) const noexcept {
    if (!o.exclude.empty() && o.exclude[to_size(j)] != 0) return false;
    return !check_finite || row_is_finite(p, j, dims);
  }

  // NaN in dist marks a row that is never assigned and never wins (brute_force and generic).
  void mark_excluded(const PointsView<Scalar>& p, std::ptrdiff_t dims, const FpsOptions& o,
                     bool check_finite) noexcept {
    const Scalar nan = std::numeric_limits<Scalar>::quiet_NaN();
    for (std::ptrdiff_t j = 0; j < p.rows(); ++j) {
      dist_[to_size(j)] = selectable(p, j, dims, o, check_finite) ? Scalar(0) : nan;
    }
  }

  // Sample rows sit on separate cache lines.
  [[nodiscard]] std::size_t sample_stride() const noexcept {
    return align_workspace(to_size(max_dims_) * sizeof(Scalar)) / sizeof(Scalar);
  }

  [[nodiscard]] static std::ptrdiff_t block_points(std::ptrdiff_t dims) noexcept {
    return detail::brute_block_vectors(dims) * detail::kLanes<Scalar>;
  }

  [[nodiscard]] static std::ptrdiff_t block_count(std::ptrdiff_t n, std::ptrdiff_t dims) noexcept {
    const std::ptrdiff_t B = block_points(dims);
    return (n + B - 1) / B;
  }

  // Blocks [blk_begin, blk_end) of the brute-force layout (detail::update_blocks). The last
  // block's padding has coordinates 0 and distance NaN: it is computed with the block but never
  // assigned and never selected.
  void fill_blocks(const PointsView<Scalar>& p, std::ptrdiff_t dims, std::ptrdiff_t blk_begin,
                   std::ptrdiff_t blk_end) noexcept {
    const std::ptrdiff_t n = p.rows(), B = block_points(dims), n_blk = block_count(n, dims);
    Scalar* out = soa_.data() + blk_begin * dims * B;
    for (std::ptrdiff_t blk = blk_begin; blk < blk_end; ++blk) {
      for (std::ptrdiff_t k = 0; k < dims; ++k) {
        for (std::ptrdiff_t b = 0; b < B; ++b, ++out) {
          const std::ptrdiff_t j = blk * B + b;
          *out = j < n ? p(j, k) : Scalar(0);
        }
      }
    }
    if (blk_end < n_blk) return;
    const Scalar nan = std::numeric_limits<Scalar>::quiet_NaN();
    for (std::ptrdiff_t j = n; j < n_blk * B; ++j) dist_[to_size(j)] = nan;
  }

  static void load_sample(const PointsView<Scalar>& p, std::ptrdiff_t s, std::ptrdiff_t dims,
                          Scalar* out) noexcept {
    for (std::ptrdiff_t k = 0; k < dims; ++k) out[k] = p(s, k);
  }

  void load_sample(const PointsView<Scalar>& p, std::ptrdiff_t s, std::ptrdiff_t dims) noexcept {
    load_sample(p, s, dims, sample_.data());
  }

  // Returns the argmax (value, original index) after applying sample s (pruned and generic
  // paths; brute force runs brute_step).
  detail::RangeMax<Scalar> apply(FpsPath path, const PointsView<Scalar>& p, std::ptrdiff_t dims,
                                 std::ptrdiff_t s, bool first, const FpsOptions& o) noexcept {
    if constexpr (kSeparable) {
      if (path == FpsPath::pruned) return apply_pruned(p, dims, s, first, o);
    }
    return apply_generic(p, s, first, o);
  }

  // ---- The brute-force loop, with look-ahead ----------------------------------------------
  // A pass applies the sample s and, past the seeds, also a guess at the sample after it: the
  // point with the largest distance other than s, which stays the argmax unless s comes closer
  // to it than its distance. Both updates read each block once (detail::update_blocks with two
  // samples); the distances after s alone go to the other buffer. If the argmax after s is the
  // guess, the next call, which applies exactly that point, costs nothing: its distances and
  // argmax are already there. Otherwise the buffers swap and the guess's work is dropped. Every
  // distance is the one a pass of its own computes, so the indices, radii and distances are
  // those of one sample per pass; only the time changes (docs/sampling.md: about 96 % of the
  // guesses hold at 2048 x 30).

  // A range's argmax and runner-up after a pass's first sample (ranks 0, 1) and, for a pass
  // with a guess, after both (2, 3): what a participant publishes. With float it fits one
  // cache line with the exchange's round count.
  struct Published {
    Scalar value[4];
    std::int64_t pos[4];
    std::int32_t stalls;
  };

  // A run of whole blocks and the two distance buffers holding its positions (index 0 = the
  // run's first position), each with its block maxima. A participant's runs live in its own
  // region of part_, apart from the others': with the buffers side by side, the hardware
  // prefetching past one participant's end fetched lines the next one writes every pass, and
  // the shared lines cost 2048 x 30 on 2 threads a third of its time (docs/sampling.md).
  struct Run {
    std::ptrdiff_t blk_begin = 0;
    std::ptrdiff_t blk_end = 0;
    Scalar* dist[2] = {nullptr, nullptr};
    Scalar* block_max[2] = {nullptr, nullptr};
  };

  // One participant's state in the loop: its runs (one, or every participant's once participant
  // 0 goes on alone) and what the look-ahead carries from pass to pass.
  struct BruteLoop {
    Run runs[kMaxParticipants];
    int n_runs = 1;
    Scalar* sample = nullptr;   // two rows, sample_stride() apart: the sample and the guess
    bool look_ahead = false;    // guesses are made (looks_ahead(): the options and the cloud)
    int cur = 0;                // which buffer of every run holds the current distances
    std::ptrdiff_t calls = 0;   // samples applied so far (the seeds come first) ...
    std::ptrdiff_t passes = 0;  // ... and passes made for them
    detail::RangeMax<Scalar> guess{Scalar(-1), -1};
    bool pending = false;  // the current distances already include the guess ...
    detail::RangeMax<Scalar> pending_best{Scalar(-1), -1};  // ... and this is their argmax
  };

  // At the end of the loop: a guess the loop never took (the last pass's, which held) is not in
  // the final distances; they are the other buffer's, from before it.
  static void settle(BruteLoop& L) noexcept {
    if (L.pending) L.cur = 1 - L.cur;
    L.pending = false;
  }

  // What a pass's values are combined over: every participant's, in participant order, or a
  // lone loop's own runs.
  struct Shared {
    const Published* all;
    int count;
  };
  // brute_step's `share` for a loop alone: its own runs' values.
  struct Alone {
    Shared operator()(const Published* mine, int n_runs) const noexcept { return {mine, n_runs}; }
  };

  [[nodiscard]] static bool looks_ahead(const FpsOptions& o, std::ptrdiff_t n,
                                        std::ptrdiff_t dims) noexcept {
    if (o.tie_rule == TieRule::cuda_blocks || o.look_ahead == LookAhead::never) return false;
    return o.look_ahead == LookAhead::always ||
           (dims >= kLookAheadMinDims &&
            to_size(n) * to_size(dims) * sizeof(Scalar) >= kLookAheadMinBytes);
  }

  // The one-thread loop: one run over every block, in dist_ / dist_alt_ themselves.
  BruteLoop whole_cloud_loop(std::ptrdiff_t n, std::ptrdiff_t dims, const FpsOptions& o) noexcept {
    BruteLoop L;
    L.runs[0] = {0,
                 block_count(n, dims),
                 {dist_.data(), dist_alt_.data()},
                 {block_max_.data(), block_max_alt_.data()}};
    L.sample = sample_.data();
    L.look_ahead = looks_ahead(o, n, dims);
    return L;
  }

  // Participant q's region of part_ (regions apart by part_stride()): its run's buffers ...
  [[nodiscard]] Run participant_run(std::size_t q, std::ptrdiff_t blk_begin,
                                    std::ptrdiff_t blk_end) const noexcept {
    const std::size_t points = part_points();
    Scalar* base = part_.data() + q * part_stride();
    Scalar* bm = base + 2 * points;
    return {blk_begin, blk_end, {base, base + points}, {bm, bm + part_block_max()}};
  }
  // ... and its two sample rows, which are rewritten every pass too.
  [[nodiscard]] Scalar* participant_sample(std::size_t q) const noexcept {
    return part_.data() + q * part_stride() + 2 * part_points() + 2 * part_block_max();
  }

  // Positions one participant's run can hold: at most half the cloud's blocks plus one, since
  // runs exist from 2 participants up, plus the padding.
  [[nodiscard]] std::size_t part_points() const noexcept {
    const std::ptrdiff_t b_max = detail::brute_block_vectors(8) * detail::kLanes<Scalar>;
    return align_workspace(to_size(max_points_ / 2 + 2 * b_max + detail::kRangePadding<Scalar>) *
                           sizeof(Scalar)) /
           sizeof(Scalar);
  }
  // Block maxima of one buffer: kLanes per block of at least 4 kernel vectors.
  [[nodiscard]] std::size_t part_block_max() const noexcept {
    return align_workspace((part_points() / 4 + to_size(detail::kLanes<Scalar>)) * sizeof(Scalar)) /
           sizeof(Scalar);
  }
  // One region: two buffers and their block maxima, two sample rows, then a gap of
  // kPartGapBytes, which is what keeps the prefetchers off the next region (1 KB already did,
  // measured).
  static constexpr std::size_t kPartGapBytes = 4096;
  [[nodiscard]] std::size_t part_stride() const noexcept {
    return 2 * part_points() + 2 * part_block_max() + 2 * sample_stride() +
           kPartGapBytes / sizeof(Scalar);
  }

  // Copies a run's distances between its buffer `cur` and dist_ at the run's place (in: from
  // dist_; out: back).
  void copy_run(const Run& run, int cur, std::ptrdiff_t dims, bool in) noexcept {
    const std::ptrdiff_t B = block_points(dims);
    Scalar* global = dist_.data() + run.blk_begin * B;
    const std::ptrdiff_t count = (run.blk_end - run.blk_begin) * B;
    if (in) {
      std::copy_n(global, count, run.dist[cur]);
    } else {
      std::copy_n(run.dist[cur], count, global);
    }
  }

  template <int Dims, bool First, int Samples, bool Second>
  detail::BlocksMax<Scalar, Samples> run_blocks(std::ptrdiff_t dims,
                                                const Scalar* const (&samples)[Samples],
                                                const Run& run, int cur) noexcept {
    // Only separable metrics reach the vectorised kernels; the guard keeps an explicit
    // instantiation with any other metric compiling (members are instantiated even if unused).
    if constexpr (kSeparable) {
      const std::ptrdiff_t B = block_points(dims), nb = run.blk_end - run.blk_begin;
      const Scalar* blocks = soa_.data() + run.blk_begin * dims * B;
      Scalar* alt = Samples == 2 ? run.dist[1 - cur] : nullptr;
      Scalar* alt_max = Samples == 2 ? run.block_max[1 - cur] : nullptr;
      if (Dims < 0 && detail::brute_block_vectors(dims) == 8) {
        return detail::update_blocks<Metric, Dims, First, 8, Samples, Second>(
            blocks, dims, samples, run.dist[cur], alt, run.block_max[cur], alt_max, 0, nb);
      }
      static_assert(detail::brute_block_vectors(3) == 4, "run_blocks: the D = 3 block width");
      return detail::update_blocks<Metric, Dims, First, 4, Samples, Second>(
          blocks, dims, samples, run.dist[cur], alt, run.block_max[cur], alt_max, 0, nb);
    } else {
      return {};
    }
  }

  // One pass over a run: the largest distances after the sample and, if `pair`, after the
  // guess too ([1]); the runner-ups only when the loop looks ahead.
  template <int Dims>
  detail::BlocksMax<Scalar, 2> brute_pass(const BruteLoop& L, const Run& run, std::ptrdiff_t dims,
                                          bool first, bool pair) noexcept {
    if (pair) {
      const Scalar* const samples[2] = {L.sample, L.sample + sample_stride()};
      return run_blocks<Dims, false, 2, true>(dims, samples, run, L.cur);
    }
    const Scalar* const samples[1] = {L.sample};
    detail::BlocksMax<Scalar, 1> m;
    if (L.look_ahead) {
      m = first ? run_blocks<Dims, true, 1, true>(dims, samples, run, L.cur)
                : run_blocks<Dims, false, 1, true>(dims, samples, run, L.cur);
    } else {
      m = first ? run_blocks<Dims, true, 1, false>(dims, samples, run, L.cur)
                : run_blocks<Dims, false, 1, false>(dims, samples, run, L.cur);
    }
    return {{m.after[0], Scalar(-1)}, {m.second[0], Scalar(-1)}};
  }

  // One distance buffer of a run after a pass, for finding positions (relative to the run).
  struct PassView {
    const Scalar* dist;
    const Scalar* block_max;
    std::ptrdiff_t block_points, blocks, points;

    template <bool Last>
    [[nodiscard]] std::ptrdiff_t find(Scalar value, std::ptrdiff_t skip) const noexcept {
      return detail::find_in_blocks<Last>(dist, block_max, block_points, 0, blocks, points, value,
                                          skip);
    }
    // The position of the maximum m: the scan's argmax; -1 if m is -1.
    [[nodiscard]] detail::RangeMax<Scalar> best(Scalar m, bool highest) const noexcept {
      if (!(m > Scalar(-1))) return {Scalar(-1), -1};
      return {m, highest ? find<true>(m, -1) : find<false>(m, -1)};
    }
    // Where the next largest distance `next` (from the pass) is, other than at best: the lowest
    // such position. It only ever becomes a guess, never a result.
    [[nodiscard]] detail::RangeMax<Scalar> runner_up(detail::RangeMax<Scalar> best,
                                                     Scalar next) const noexcept {
      if (best.pos < 0 || !(next > Scalar(-1))) return {Scalar(-1), -1};
      return {next, find<false>(next, best.pos)};
    }
  };

  // A guess is worth a pass only if its distance can still be the next radius.
  static detail::RangeMax<Scalar> usable(detail::RangeMax<Scalar> g) noexcept {
    return g.pos >= 0 && g.value > Scalar(0) ? g : detail::RangeMax<Scalar>{Scalar(-1), -1};
  }

  // Run order, strict `>` (`>=` for highest_index): the one-thread scan's answer, since the
  // runs ascend.
  static detail::RangeMax<Scalar> combine(const Published* all, int T, int rank,
                                          bool highest) noexcept {
    detail::RangeMax<Scalar> best{Scalar(-1), -1};
    for (int r = 0; r < T; ++r) {
      const Scalar v = all[r].value[rank];
      const std::ptrdiff_t pos = static_cast<std::ptrdiff_t>(all[r].pos[rank]);
      if (pos >= 0 && (best.pos < 0 || (highest ? v >= best.value : v > best.value))) {
        best = {v, pos};
      }
    }
    return best;
  }

  // The guess after a pass from every run's ranks `rank` (argmax) and `rank + 1` (runner-up):
  // the largest distance other than at `best`.
  static detail::RangeMax<Scalar> combine_guess(const Published* all, int T, int rank,
                                                detail::RangeMax<Scalar> best) noexcept {
    detail::RangeMax<Scalar> g{Scalar(-1), -1};
    for (int r = 0; r < T; ++r) {
      const int k = all[r].pos[rank] == best.pos ? rank + 1 : rank;
      if (all[r].pos[k] >= 0 && (g.pos < 0 || all[r].value[k] > g.value)) {
        g = {all[r].value[k], static_cast<std::ptrdiff_t>(all[r].pos[k])};
      }
    }
    return usable(g);
  }

  // Ranks `rank` and `rank + 1` of a run's values, in cloud positions.
  static void pack(Published& out, int rank, std::ptrdiff_t first, detail::RangeMax<Scalar> best,
                   detail::RangeMax<Scalar> second) noexcept {
    out.value[rank] = best.value;
    out.pos[rank] = best.pos < 0 ? -1 : static_cast<std::int64_t>(first + best.pos);
    out.value[rank + 1] = second.value;
    out.pos[rank + 1] = second.pos < 0 ? -1 : static_cast<std::int64_t>(first + second.pos);
  }

  // Applies sample s in loop L (the seeds first, then each call's argmax, as run_loop does)
  // and returns the argmax after it. share(mine, n_runs) returns the values to combine: the
  // loop's own (Alone), or, for a participant with one run, every participant's once it has
  // published its own.
  template <class Share>
  detail::RangeMax<Scalar> brute_step(BruteLoop& L, const PointsView<Scalar>& p,
                                      std::ptrdiff_t dims, std::ptrdiff_t s, bool first,
                                      bool highest, std::ptrdiff_t n_initial,
                                      const Share& share) noexcept {
    const std::ptrdiff_t call = L.calls++;
    if (L.pending) {
      L.pending = false;
      return L.pending_best;
    }
    ++L.passes;
    // Only past the seeds is the next call's sample this pass's argmax, which a guess targets.
    const bool pair = L.look_ahead && !first && call + 1 >= n_initial && L.guess.pos >= 0;
    load_sample(p, s, dims, L.sample);
    if (pair) load_sample(p, L.guess.pos, dims, L.sample + sample_stride());
    const std::ptrdiff_t B = block_points(dims), n = p.rows();
    Published mine[kMaxParticipants]{};
    for (int r = 0; r < L.n_runs; ++r) {
      const Run& run = L.runs[r];
      const detail::BlocksMax<Scalar, 2> m = dims == 3 ? brute_pass<3>(L, run, dims, first, pair)
                                                       : brute_pass<-1>(L, run, dims, first, pair);
      const std::ptrdiff_t first_pos = run.blk_begin * B, blocks = run.blk_end - run.blk_begin;
      const std::ptrdiff_t points = std::min(blocks * B, n - first_pos);
      const PassView after_both{run.dist[L.cur], run.block_max[L.cur], B, blocks, points};
      const PassView after_first =
          pair ? PassView{run.dist[1 - L.cur], run.block_max[1 - L.cur], B, blocks, points}
               : after_both;
      const detail::RangeMax<Scalar> b0 = after_first.best(m.after[0], highest);
      pack(mine[r], 0, first_pos, b0, after_first.runner_up(b0, m.second[0]));
      if (pair) {
        const detail::RangeMax<Scalar> b2 = after_both.best(m.after[1], highest);
        pack(mine[r], 2, first_pos, b2, after_both.runner_up(b2, m.second[1]));
      }
    }
    const Shared shared = share(mine, L.n_runs);
    const Published* all = shared.all;
    const int count = shared.count;
    const detail::RangeMax<Scalar> best = combine(all, count, 0, highest);
    if (pair && best.pos == L.guess.pos && best.value > Scalar(0)) {
      L.pending = true;
      L.pending_best = combine(all, count, 2, highest);
      L.guess = combine_guess(all, count, 2, L.pending_best);
    } else {
      if (pair) L.cur = 1 - L.cur;
      L.guess = L.look_ahead ? combine_guess(all, count, 0, best)
                             : detail::RangeMax<Scalar>{Scalar(-1), -1};
    }
    return best;
  }

  // How many of the pool's threads sample() uses: 1 (the caller alone) unless the brute-force
  // path with a scan tie rule has enough work for each participant.
  [[nodiscard]] int parallel_participants(const ThreadPool* pool, FpsPath path, std::ptrdiff_t n,
                                          std::ptrdiff_t dims, const FpsOptions& o) const noexcept {
    if (pool == nullptr || path != FpsPath::brute_force || o.tie_rule == TieRule::cuda_blocks ||
        n * dims < kParallelMinWork) {
      return 1;
    }
    const std::ptrdiff_t limit = std::min<std::ptrdiff_t>(
        {std::ptrdiff_t{pool->threads()}, std::ptrdiff_t{kMaxParticipants}, block_count(n, dims)});
    return static_cast<int>(limit);
  }

  // The brute-force loop on `participants` threads of `pool`: participant q owns the block range
  // ThreadPool::partition(blocks, participants, q), in its own region, and runs the whole loop
  // (brute_step); after each pass the participants publish their ranges' values and all combine
  // them alike, so they take the same decisions. Once a participant has stalled in
  // kStallsBeforeOneThread rounds (it had to yield waiting: a peer is off its core), participant
  // 0 goes on alone with every range (the others have published their last pass, so their
  // regions are complete) and the others stop; each point's arithmetic is the same on any split,
  // so the results are. At the end the distances go back to dist_; `passes` gets participant
  // 0's count.
  template <class RunLoop>
  LoopEnd run_parallel(ThreadPool& pool, int participants, const PointsView<Scalar>& p,
                       std::ptrdiff_t dims, const FpsOptions& o, std::ptrdiff_t n_initial,
                       std::ptrdiff_t& passes, const RunLoop& run_loop) noexcept {
    using Exchange = detail::RoundExchange<Published, kMaxParticipants>;
    Exchange exchange;
    const bool highest = o.tie_rule == TieRule::highest_index;
    const std::ptrdiff_t n = p.rows(), n_blk = block_count(n, dims);
    const auto T = to_size(participants);
    Run runs[kMaxParticipants];
    for (std::size_t q = 0; q < T; ++q) {
      const auto range = ThreadPool::partition(to_size(n_blk), T, q);
      runs[q] = participant_run(q, static_cast<std::ptrdiff_t>(range.first),
                                static_cast<std::ptrdiff_t>(range.second));
    }
    LoopEnd end0{0, {Scalar(-1), -1}, false};
    pool.parallel_for(T, [&](std::size_t q_begin, std::size_t q_end) noexcept {
      for (std::size_t q = q_begin; q < q_end; ++q) {  // one participant per task: T <= threads
        BruteLoop L;
        L.runs[0] = runs[q];
        L.sample = participant_sample(q);
        L.look_ahead = looks_ahead(o, n, dims);
        fill_blocks(p, dims, runs[q].blk_begin, runs[q].blk_end);
        copy_run(runs[q], 0, dims, true);
        std::uint64_t round = 0;
        int stalls = 0;
        bool split = true;
        Published all[kMaxParticipants];
        const auto share = [&](const Published* mine_runs, int) noexcept -> Shared {
          Published mine = mine_runs[0];
          mine.stalls = stalls;
          exchange.publish(static_cast<int>(q), round, mine);
          int most_stalls = 0;
          bool stalled = false;
          for (std::size_t r = 0; r < T; ++r) {
            all[r] = r == q ? mine : exchange.read(static_cast<int>(r), round, stalled);
            most_stalls = std::max(most_stalls, all[r].stalls);
          }
          // Every participant decides from the same published values (a stall seen while reading
          // this round is published with the next one), so all switch in the same round. Round
          // 0's wait includes the pool waking its workers: not a stall.
          if (stalled && round > 0) ++stalls;
          ++round;
          split = most_stalls < kStallsBeforeOneThread;
          if (!split && q == 0) {
            for (std::size_t r = 0; r < T; ++r) L.runs[r] = runs[r];
            L.n_runs = participants;
          }
          return {all, participants};
        };
        const auto apply_part = [&](std::ptrdiff_t s, bool first) noexcept {
          if (!split) {
            if (q != 0) return detail::RangeMax<Scalar>{Scalar(-1), -1};  // 0 goes on alone
            return brute_step(L, p, dims, s, first, highest, n_initial, Alone{});
          }
          return brute_step(L, p, dims, s, first, highest, n_initial, share);
        };
        const LoopEnd e = run_loop(apply_part, q == 0);
        settle(L);
        // After a switch, participant 0 alone owns every region.
        if (split || q == 0) {
          for (int r = 0; r < L.n_runs; ++r) copy_run(L.runs[r], L.cur, dims, false);
        }
        if (q == 0) {
          end0 = e;
          passes = L.passes;
        }
      }
    });
    return end0;
  }

  // DGL CUDA: thread t scans j = t, t + T, ... keeping its first maximum; thread 0 then reduces
  // threads in order with a strict `>`. Among the maxima: smallest j mod T, then smallest j.
  [[nodiscard]] std::ptrdiff_t cuda_pick(Scalar max_value, std::ptrdiff_t n,
                                         const FpsOptions& o) const noexcept {
    std::ptrdiff_t pick = -1;
    for (std::ptrdiff_t j = 0; j < n; ++j) {
      if (!(dist_[to_size(j)] == max_value)) continue;
      if (pick < 0 || j % o.cuda_threads < pick % o.cuda_threads) pick = j;
      if (pick % o.cuda_threads == 0) break;  // nothing later can beat residue 0
    }
    return pick;
  }

  detail::RangeMax<Scalar> apply_generic(const PointsView<Scalar>& p, std::ptrdiff_t s, bool first,
                                         const FpsOptions& o) noexcept {
    const RowView<Scalar> sample_row = p.row(s);
    detail::RangeMax<Scalar> best{Scalar(-1), -1};
    const bool highest = o.tie_rule == TieRule::highest_index;
    for (std::ptrdiff_t j = 0; j < p.rows(); ++j) {
      const Scalar d = metric_(p.row(j), sample_row);
      Scalar& dj = dist_[to_size(j)];
      if (first) {
        if (dj == dj) dj = d;
      } else if (dj > d) {
        dj = d;
      }
      if (highest ? (dj >= best.value) : (dj > best.value)) best = {dj, j};
    }
    if (o.tie_rule == TieRule::cuda_blocks && best.pos >= 0)
      best.pos = cuda_pick(best.value, p.rows(), o);
    return best;
  }

  detail::RangeMax<Scalar> apply_pruned(const PointsView<Scalar>& p, std::ptrdiff_t dims,
                                        std::ptrdiff_t s, bool first,
                                        const FpsOptions& o) noexcept {
    load_sample(p, s, dims);
    if constexpr (kSeparable) {  // the pruned path exists for separable metrics only
      return buckets_.apply(sample_.data(), first, o.tie_rule == TieRule::highest_index);
    } else {
      return {Scalar(-1), -1};
    }
  }

  void write_distances(FpsPath path, std::ptrdiff_t n, Span<Scalar> out) const noexcept {
    const auto valid = [](Scalar v) noexcept { return v == v ? v : Scalar(-1); };
    if constexpr (kSeparable) {
      if (path == FpsPath::pruned) {
        buckets_.write_distances(n, out);
        return;
      }
    }
    for (std::ptrdiff_t j = 0; j < n; ++j) {
      out[to_size(j)] = valid(dist_[to_size(j)]);
    }
  }

  void carve(BufferLayout& layout, std::ptrdiff_t max_points, std::ptrdiff_t max_dims) noexcept {
    max_points_ = max_points;
    max_dims_ = max_dims;
    const auto n = to_size(max_points_);
    const auto d = to_size(max_dims_);
    const auto pad = to_size(detail::kRangePadding<Scalar>);
    dist_ = layout.take<Scalar>(n + pad);
    if constexpr (kSeparable) {
      soa_ = layout.take<Scalar>((n + pad) * d);  // whole blocks of at most `pad` points
      dist_alt_ = layout.take<Scalar>(n + pad);
      block_max_ = layout.take<Scalar>(n + pad);  // at most one lane maximum per point
      block_max_alt_ = layout.take<Scalar>(n + pad);
      part_ = layout.take<Scalar>(part_stride() * to_size(kMaxParticipants));
      sample_ = layout.take<Scalar>(2 * sample_stride());
      buckets_.carve(layout, max_points_, std::min(max_dims_, kPrunedMaxDims));
    }
  }

  Metric metric_;
  Workspace owned_;  // the block, when the sampler owns its buffers
  std::ptrdiff_t max_points_ = 0;
  std::ptrdiff_t max_dims_ = 0;
  Span<Scalar> dist_;
  Span<Scalar> dist_alt_;       // brute force: a pass's distances after its first sample
  Span<Scalar> block_max_;      // brute force: the block maxima of dist_ ...
  Span<Scalar> block_max_alt_;  // ... and of dist_alt_
  Span<Scalar> part_;           // brute force on several threads: each participant's region
  Span<Scalar> soa_;            // the blocked layout of fill_blocks
  Span<Scalar> sample_;         // one thread: the sample's and the guess's coordinates
  struct NoBuckets {};
  std::conditional_t<kSeparable, detail::BucketIndex<Scalar, Metric>, NoBuckets> buckets_;
};

}  // namespace adapt3r::sampling
