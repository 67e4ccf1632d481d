// SPDX-License-Identifier: MIT
// BucketIndex: the exact spatially pruned FPS path (boxed buckets, provable skips, argmax tree).
#pragma once

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>

#include "adapt3r/compute/workspace.hpp"
#include "adapt3r/config.hpp"
#include "adapt3r/core/index.hpp"
#include "adapt3r/core/span.hpp"
#include "adapt3r/sampling/detail/fps_kernels.hpp"
#include "adapt3r/sampling/point_view.hpp"

namespace adapt3r::sampling::detail {

/// Bucket index of one cloud for FPS with a separable metric (metrics.hpp).
///
/// Build (per cloud, O(N) per level, no comparison sort): the selectable rows are split by a
/// uniform grid over their bounding box into cells of about `target` points, by a stable
/// counting sort; cells larger than `max` points are split again the same way, down to
/// kMaxDepth levels. Every leaf cell is a bucket with its exact bounding box. Stability keeps
/// the original indices ascending inside each bucket, so the kernel's "lowest position" is the
/// lowest index and no per-bucket sort is needed.
///
/// Step (per sample s): lb[b] = box_lower_bound(s) for all buckets (vectorised); a bucket with
/// max[b] <= lb[b] is skipped because none of its distances can change (see box_lower_bound
/// for why that is exact in floating point); the others run the same fused kernel as brute
/// force on their range. A tournament tree over (max, index) gives the global argmax after
/// O(log B) work per updated bucket.
template <class Scalar, class Metric>
class BucketIndex {
 public:
  /// Smallest accepted target bucket size: it bounds the counting-sort scratch (carve()).
  static constexpr std::ptrdiff_t kMinTargetBucket = 16;
  static constexpr int kMaxDepth = 16;

  /// Lays out the buffers for clouds of up to max_points rows and max_dims columns.
  void carve(BufferLayout& layout, std::ptrdiff_t max_points, std::ptrdiff_t max_dims) noexcept {
    const auto n = to_size(max_points);
    const auto d = to_size(max_dims);
    max_points_ = max_points;
    const auto pad = to_size(kRangePadding<Scalar>);
    soa_ = layout.take<Scalar>(n * d + pad);
    dist_ = layout.take<Scalar>(n + pad);
    order_ = layout.take<std::ptrdiff_t>(n);
    scratch_ = layout.take<std::ptrdiff_t>(n);
    cell_ = layout.take<std::int32_t>(n);
    // Each level of the split stack holds <= n / kMinTargetBucket + 2 cells; kMaxDepth levels.
    hist_ = layout.take<std::ptrdiff_t>(n + 2 * kMaxDepth + 8);
    const std::size_t nb = n + 1;
    bucket_begin_ = layout.take<std::ptrdiff_t>(nb);
    bucket_end_ = layout.take<std::ptrdiff_t>(nb);
    bucket_pos_ = layout.take<std::ptrdiff_t>(nb);
    bucket_max_ = layout.take<Scalar>(nb);
    lower_bound_ = layout.take<Scalar>(nb);
    box_lo_ = layout.take<Scalar>(nb * d);
    box_hi_ = layout.take<Scalar>(nb * d);
    std::size_t p = 1;
    while (p < nb) p *= 2;
    tree_ = layout.take<std::ptrdiff_t>(2 * p);
  }

  /// Groups the selectable rows of `points` (first `dims` columns) into buckets. Returns false,
  /// building nothing, when a row has a NaN/inf coordinate and `drop_non_finite` is false.
  /// @pre points.rows() <= max_points, dims <= max_dims of carve()
  bool build(const PointsView<Scalar>& points, std::ptrdiff_t dims,
             Span<const std::uint8_t> exclude, bool drop_non_finite, std::ptrdiff_t target,
             std::ptrdiff_t max) noexcept {
    dims_ = dims;
    target_ = target < kMinTargetBucket ? kMinTargetBucket : target;
    max_bucket_ = max < target_ ? target_ : max;
    std::ptrdiff_t m = 0;
    for (std::ptrdiff_t j = 0; j < points.rows(); ++j) {
      if (!exclude.empty() && exclude[to_size(j)] != 0) continue;
      bool finite = true;
      for (std::ptrdiff_t k = 0; k < dims; ++k) finite = finite && std::isfinite(points(j, k));
      if (!finite) {
        if (!drop_non_finite) return false;
        continue;
      }
      order_[to_size(m++)] = j;
    }
    n_positions_ = m;
    n_buckets_ = 0;
    if (m > 0) split(points, 0, m, 0, 0);
    Scalar* soa = soa_.data();
    for (std::ptrdiff_t pos = 0; pos < m; ++pos) {
      const std::ptrdiff_t j = order_[to_size(pos)];
      for (std::ptrdiff_t k = 0; k < dims; ++k) soa[k * max_points_ + pos] = points(j, k);
      dist_[to_size(pos)] = Scalar(0);
    }
    leaves_ = 1;
    while (leaves_ < n_buckets_) leaves_ *= 2;
    return true;
  }

  [[nodiscard]] std::ptrdiff_t bucket_count() const noexcept { return n_buckets_; }

  /// Applies sample coordinates `s` (dims values) and returns the argmax as (value, original
  /// index), pos == -1 if no point is selectable.
  RangeMax<Scalar> apply(const Scalar* s, bool first, bool highest) noexcept {
    highest_ = highest;
    if (first) {
      for (std::ptrdiff_t b = 0; b < n_buckets_; ++b) update_bucket(b, s, true);
      for (std::ptrdiff_t b = 0; b < leaves_; ++b) {
        tree_[to_size(leaves_ + b)] = b < n_buckets_ ? b : -1;
      }
      for (std::ptrdiff_t v = leaves_ - 1; v >= 1; --v) {
        tree_[to_size(v)] = winner(tree_[to_size(2 * v)], tree_[to_size(2 * v + 1)]);
      }
    } else {
      if (dims_ == 3) {
        lower_bounds<3>(s);
      } else {
        lower_bounds<-1>(s);
      }
      for (std::ptrdiff_t b = 0; b < n_buckets_; ++b) {
        const auto ub = to_size(b);
        // Every dist in the bucket is <= its max <= lb <= its new distance: nothing changes.
        if (bucket_max_[ub] <= lower_bound_[ub]) continue;
        update_bucket(b, s, false);
        for (std::ptrdiff_t v = (leaves_ + b) / 2; v >= 1; v /= 2) {
          tree_[to_size(v)] = winner(tree_[to_size(2 * v)], tree_[to_size(2 * v + 1)]);
        }
      }
    }
    // The root is node 1 (with a single bucket, node 1 is that bucket's leaf).
    const std::ptrdiff_t top = n_buckets_ > 0 ? tree_[1] : -1;
    if (top < 0 || bucket_pos_[to_size(top)] < 0) return {Scalar(-1), -1};
    return {bucket_max_[to_size(top)], index_of(top)};
  }

  /// Scatters the distance field to original order: out[j] for every selectable row, -1 else.
  void write_distances(std::ptrdiff_t n, Span<Scalar> out) const noexcept {
    for (std::ptrdiff_t j = 0; j < n; ++j) out[to_size(j)] = Scalar(-1);
    for (std::ptrdiff_t pos = 0; pos < n_positions_; ++pos) {
      out[to_size(order_[to_size(pos)])] = dist_[to_size(pos)];
    }
  }

 private:
  [[nodiscard]] std::ptrdiff_t index_of(std::ptrdiff_t b) const noexcept {
    return order_[to_size(bucket_pos_[to_size(b)])];
  }

  // Tournament: larger max wins; equal maxima go to the lower (or higher) original index.
  [[nodiscard]] std::ptrdiff_t winner(std::ptrdiff_t a, std::ptrdiff_t b) const noexcept {
    if (a < 0 || bucket_pos_[to_size(a)] < 0) return b;
    if (b < 0 || bucket_pos_[to_size(b)] < 0) return a;
    const Scalar va = bucket_max_[to_size(a)];
    const Scalar vb = bucket_max_[to_size(b)];
    if (va > vb) return a;
    if (vb > va) return b;
    const bool a_lower = index_of(a) < index_of(b);
    return (a_lower != highest_) ? a : b;
  }

  void update_bucket(std::ptrdiff_t b, const Scalar* s, bool first) noexcept {
    const auto ub = to_size(b);
    const std::ptrdiff_t lo = bucket_begin_[ub], hi = bucket_end_[ub];
    RangeMax<Scalar> r;
    // Buckets are small: short blocks waste less on the masked last block.
    if (dims_ == 3) {
      r = first ? (highest_ ? run<3, true, true>(s, lo, hi) : run<3, true, false>(s, lo, hi))
                : (highest_ ? run<3, false, true>(s, lo, hi) : run<3, false, false>(s, lo, hi));
    } else {
      r = first ? (highest_ ? run<-1, true, true>(s, lo, hi) : run<-1, true, false>(s, lo, hi))
                : (highest_ ? run<-1, false, true>(s, lo, hi) : run<-1, false, false>(s, lo, hi));
    }
    bucket_max_[ub] = r.value;
    bucket_pos_[ub] = r.pos;
  }

  template <int Dims, bool First, bool Highest>
  RangeMax<Scalar> run(const Scalar* s, std::ptrdiff_t begin, std::ptrdiff_t end) noexcept {
    return update_range<Metric, Dims, First, Highest, 2>(soa_.data(), max_points_, dims_, s,
                                                         dist_.data(), begin, end);
  }

  template <int Dims>
  ADAPT3R_NO_FP_CONTRACT void lower_bounds(const Scalar* ADAPT3R_RESTRICT s) noexcept {
    ADAPT3R_FP_CONTRACT_OFF_SCOPE
    const std::ptrdiff_t n_dims = Dims > 0 ? Dims : dims_;
    const std::ptrdiff_t nb = n_buckets_;
    const std::ptrdiff_t ldb = max_points_ + 1;
    Scalar* ADAPT3R_RESTRICT lb = lower_bound_.data();
    for (std::ptrdiff_t b = 0; b < nb; ++b) lb[b] = Scalar(0);
    for (std::ptrdiff_t k = 0; k < n_dims; ++k) {
      const Scalar* ADAPT3R_RESTRICT lo = box_lo_.data() + k * ldb;
      const Scalar* ADAPT3R_RESTRICT hi = box_hi_.data() + k * ldb;
      const Scalar sk = s[k];
      for (std::ptrdiff_t b = 0; b < nb; ++b) {
        // At most one of the two gaps is positive (lo <= hi), so the sum is that gap exactly.
        const Scalar below = lo[b] - sk;
        const Scalar above = sk - hi[b];
        const Scalar g =
            (below > Scalar(0) ? below : Scalar(0)) + (above > Scalar(0) ? above : Scalar(0));
        lb[b] = Metric::accumulate(lb[b], g);
      }
    }
  }

  void make_bucket(const PointsView<Scalar>& p, std::ptrdiff_t begin, std::ptrdiff_t end) noexcept {
    const std::ptrdiff_t b = n_buckets_++;
    const auto ub = to_size(b);
    const std::ptrdiff_t ldb = max_points_ + 1;
    bucket_begin_[ub] = begin;
    bucket_end_[ub] = end;
    bucket_max_[ub] = Scalar(-1);
    bucket_pos_[ub] = -1;
    for (std::ptrdiff_t k = 0; k < dims_; ++k) {
      Scalar lo = std::numeric_limits<Scalar>::infinity();
      Scalar hi = -lo;
      for (std::ptrdiff_t q = begin; q < end; ++q) {
        const Scalar v = p(order_[to_size(q)], k);
        lo = v < lo ? v : lo;
        hi = v > hi ? v : hi;
      }
      box_lo_[to_size(k * ldb + b)] = lo;
      box_hi_[to_size(k * ldb + b)] = hi;
    }
  }

  // Splits order_[begin, end) by a grid over its bounding box; hist_[hist_base, ...) is this
  // level's scratch (children use the part after it).
  void split(const PointsView<Scalar>& p, std::ptrdiff_t begin, std::ptrdiff_t end, int depth,
             std::ptrdiff_t hist_base) noexcept {
    const std::ptrdiff_t n = end - begin;
    if (n <= max_bucket_ || depth >= kMaxDepth) {
      make_bucket(p, begin, end);
      return;
    }
    constexpr int kMaxGridDims = 8;
    const std::ptrdiff_t gd = dims_ < kMaxGridDims ? dims_ : kMaxGridDims;
    Scalar lo[kMaxGridDims], extent[kMaxGridDims];
    for (std::ptrdiff_t k = 0; k < gd; ++k) {
      Scalar a = std::numeric_limits<Scalar>::infinity(), b = -a;
      for (std::ptrdiff_t q = begin; q < end; ++q) {
        const Scalar v = p(order_[to_size(q)], k);
        a = v < a ? v : a;
        b = v > b ? v : b;
      }
      lo[k] = a;
      extent[k] = b - a;
    }
    // Cubic cells of side `side` over the dimensions that are wider than a cell.
    const double cells_wanted = static_cast<double>(n) / static_cast<double>(target_);
    bool used[kMaxGridDims];
    for (std::ptrdiff_t k = 0; k < gd; ++k) used[k] = extent[k] > Scalar(0);
    double side = 0;
    for (int round = 0; round < kMaxGridDims; ++round) {
      double log_volume = 0;
      int m = 0;
      for (std::ptrdiff_t k = 0; k < gd; ++k) {
        if (used[k]) {
          log_volume += std::log(static_cast<double>(extent[k]));
          ++m;
        }
      }
      if (m == 0) break;
      side = std::exp((log_volume - std::log(cells_wanted)) / m);
      bool changed = false;
      for (std::ptrdiff_t k = 0; k < gd; ++k) {
        if (used[k] && static_cast<double>(extent[k]) < side) {
          used[k] = false;
          changed = true;
        }
      }
      if (!changed) break;
    }
    std::ptrdiff_t grid[kMaxGridDims];
    std::ptrdiff_t cells = 1;
    for (std::ptrdiff_t k = 0; k < gd; ++k) {
      grid[k] = 1;
      if (used[k] && side > 0) {
        const double g = std::floor(static_cast<double>(extent[k]) / side);
        grid[k] = g < 1 ? 1 : static_cast<std::ptrdiff_t>(g);
      }
      cells *= grid[k];
    }
    const auto max_cells = static_cast<std::ptrdiff_t>(cells_wanted) + 1;
    while (cells > max_cells) {  // guards the floor() bound against rounding
      std::ptrdiff_t widest = 0;
      for (std::ptrdiff_t k = 1; k < gd; ++k) widest = grid[k] > grid[widest] ? k : widest;
      cells = cells / grid[widest] * (grid[widest] - 1);
      --grid[widest];
    }
    if (cells <= 1) {  // identical points, or nothing to split along
      make_bucket(p, begin, end);
      return;
    }
    Scalar scale[kMaxGridDims];
    for (std::ptrdiff_t k = 0; k < gd; ++k) {
      scale[k] = grid[k] > 1 ? static_cast<Scalar>(grid[k]) / extent[k] : Scalar(0);
    }
    // Stable counting sort of the range by cell.
    std::ptrdiff_t* hist = hist_.data() + hist_base;
    for (std::ptrdiff_t c = 0; c <= cells; ++c) hist[c] = 0;
    for (std::ptrdiff_t q = begin; q < end; ++q) {
      const std::ptrdiff_t j = order_[to_size(q)];
      std::ptrdiff_t c = 0;
      for (std::ptrdiff_t k = 0; k < gd; ++k) {
        auto ck = static_cast<std::ptrdiff_t>((p(j, k) - lo[k]) * scale[k]);
        ck = ck < 0 ? 0 : (ck >= grid[k] ? grid[k] - 1 : ck);
        c = c * grid[k] + ck;
      }
      cell_[to_size(q)] = static_cast<std::int32_t>(c);
      ++hist[c + 1];
    }
    for (std::ptrdiff_t c = 0; c < cells; ++c) hist[c + 1] += hist[c];
    for (std::ptrdiff_t q = begin; q < end; ++q) {
      const std::ptrdiff_t c = cell_[to_size(q)];
      scratch_[to_size(begin + hist[c]++)] = order_[to_size(q)];
    }
    for (std::ptrdiff_t q = begin; q < end; ++q) {
      order_[to_size(q)] = scratch_[to_size(q)];
    }
    // Now hist[c] is the end of cell c (relative to begin).
    std::ptrdiff_t cell_begin = 0;
    for (std::ptrdiff_t c = 0; c < cells; ++c) {
      const std::ptrdiff_t cell_end = hist[c];
      if (cell_end > cell_begin) {
        split(p, begin + cell_begin, begin + cell_end, depth + 1, hist_base + cells + 1);
      }
      cell_begin = cell_end;
    }
  }

  std::ptrdiff_t max_points_ = 0;
  std::ptrdiff_t dims_ = 0;
  std::ptrdiff_t n_positions_ = 0;
  std::ptrdiff_t n_buckets_ = 0;
  std::ptrdiff_t leaves_ = 1;
  std::ptrdiff_t target_ = 128;
  std::ptrdiff_t max_bucket_ = 384;
  bool highest_ = false;
  Span<Scalar> soa_;              // coordinate k of position q at soa_[k * max_points_ + q]
  Span<Scalar> dist_;             // by position
  Span<std::ptrdiff_t> order_;    // position -> original index
  Span<std::ptrdiff_t> scratch_;  // counting-sort buffer
  Span<std::int32_t> cell_;
  Span<std::ptrdiff_t> hist_;
  Span<std::ptrdiff_t> bucket_begin_, bucket_end_, bucket_pos_;
  Span<Scalar> bucket_max_, lower_bound_;
  Span<Scalar> box_lo_, box_hi_;  // coordinate k of bucket b at [k * (max_points_ + 1) + b]
  Span<std::ptrdiff_t> tree_;     // tournament tree over buckets, leaves at [leaves_, 2 leaves_)
};

}  // namespace adapt3r::sampling::detail
