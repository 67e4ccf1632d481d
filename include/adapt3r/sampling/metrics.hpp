// SPDX-License-Identifier: MIT
// Distance functors for farthest point sampling: squared L2 (all or first k columns), L1, cosine.
//
// A Metric returns the distance between two rows of a PointsView. Every metric must provide
//
//     Scalar operator()(RowView<Scalar> a, RowView<Scalar> b) const noexcept;
//
// returning a value >= 0 (or NaN for rows that must never be picked), 0 when a == b. It may be
// a template over Scalar. FPS only ever calls it as metric(point_j, selected_sample).
//
// A metric may also declare itself *separable*, which unlocks the vectorised and spatially
// pruned paths: d(a, b) = acc(...acc(acc(0, a_0 - b_0), a_1 - b_1)..., a_{m-1} - b_{m-1}) over
// its first m = columns(cols) coordinates, in ascending order. It then provides
//
//     static constexpr bool separable = true;
//     template <class Scalar> static Scalar accumulate(Scalar acc, Scalar diff) noexcept;
//     std::ptrdiff_t columns(std::ptrdiff_t view_cols) const noexcept;   // m <= view_cols
//
// and `accumulate` must be non-decreasing in acc and in |diff| (and even in diff) — the pruned
// path relies on that to skip buckets exactly. Mark `accumulate` ADAPT3R_NO_FP_CONTRACT when its
// evaluation order matters, as the built-in ones are.
#pragma once

#include <cmath>
#include <cstddef>
#include <type_traits>

#include "adapt3r/config.hpp"
#include "adapt3r/sampling/point_view.hpp"

namespace adapt3r::sampling {

namespace detail {
/// d = accumulate over the first m coordinates in ascending order (the separable contract).
template <class Metric, class Scalar>
ADAPT3R_NO_FP_CONTRACT Scalar separable_distance(RowView<Scalar> a, RowView<Scalar> b,
                                                 std::ptrdiff_t m) noexcept {
  ADAPT3R_FP_CONTRACT_OFF_SCOPE
  Scalar d = Scalar(0);
  for (std::ptrdiff_t k = 0; k < m; ++k) d = Metric::accumulate(d, a[k] - b[k]);
  return d;
}
}  // namespace detail

/// Squared Euclidean distance over all columns, summed in ascending column order in Scalar
/// precision without fused multiply-add: DGL's CPU FPS distance (the reference's `pos` mode).
struct SquaredL2 {
  static constexpr bool separable = true;
  /// accumulate is exactly `acc + diff * diff`, unfused: the brute-force kernel may compute it on
  /// vector types itself (detail::update_blocks).
  static constexpr bool sums_squared_differences = true;
  template <class Scalar>
  ADAPT3R_NO_FP_CONTRACT static Scalar accumulate(Scalar acc, Scalar diff) noexcept {
    ADAPT3R_FP_CONTRACT_OFF_SCOPE
    return acc + diff * diff;
  }
  [[nodiscard]] std::ptrdiff_t columns(std::ptrdiff_t view_cols) const noexcept {
    return view_cols;
  }
  template <class Scalar>
  [[nodiscard]] Scalar operator()(RowView<Scalar> a, RowView<Scalar> b) const noexcept {
    return detail::separable_distance<SquaredL2>(a, b, a.size());
  }
};

/// SquaredL2 over the first `k` columns only: the reference's `feat` mode is
/// `SquaredL2Prefix{30}` on the [N, 60] feature matrix. k must not exceed the view's columns.
struct SquaredL2Prefix {
  std::ptrdiff_t k = 0;

  static constexpr bool separable = true;
  static constexpr bool sums_squared_differences = true;  // as SquaredL2
  template <class Scalar>
  ADAPT3R_NO_FP_CONTRACT static Scalar accumulate(Scalar acc, Scalar diff) noexcept {
    ADAPT3R_FP_CONTRACT_OFF_SCOPE
    return acc + diff * diff;
  }
  /// Returns k as is: FarthestPointSampler::sample reports k > view_cols as invalid_argument.
  [[nodiscard]] std::ptrdiff_t columns(std::ptrdiff_t /*view_cols*/) const noexcept { return k; }
  template <class Scalar>
  [[nodiscard]] Scalar operator()(RowView<Scalar> a, RowView<Scalar> b) const noexcept {
    return detail::separable_distance<SquaredL2Prefix>(a, b, k < a.size() ? k : a.size());
  }
};

/// Squared Euclidean distance accumulated with a fused multiply-add per column,
/// d = fma(t, t, d): what DGL's CUDA kernel most likely computes (nvcc's default --fmad=true,
/// reference/encoder.md §6.2). Pair it with TieRule::cuda_blocks to emulate the GPU run.
struct SquaredL2Fused {
  static constexpr bool separable = true;
  template <class Scalar>
  static Scalar accumulate(Scalar acc, Scalar diff) noexcept {
    return std::fma(diff, diff, acc);
  }
  [[nodiscard]] std::ptrdiff_t columns(std::ptrdiff_t view_cols) const noexcept {
    return view_cols;
  }
  template <class Scalar>
  [[nodiscard]] Scalar operator()(RowView<Scalar> a, RowView<Scalar> b) const noexcept {
    return detail::separable_distance<SquaredL2Fused>(a, b, a.size());
  }
};

/// Manhattan distance sum |a_k - b_k|, ascending column order.
struct L1 {
  static constexpr bool separable = true;
  template <class Scalar>
  ADAPT3R_NO_FP_CONTRACT static Scalar accumulate(Scalar acc, Scalar diff) noexcept {
    ADAPT3R_FP_CONTRACT_OFF_SCOPE
    return acc + std::abs(diff);
  }
  [[nodiscard]] std::ptrdiff_t columns(std::ptrdiff_t view_cols) const noexcept {
    return view_cols;
  }
  template <class Scalar>
  [[nodiscard]] Scalar operator()(RowView<Scalar> a, RowView<Scalar> b) const noexcept {
    return detail::separable_distance<L1>(a, b, a.size());
  }
};

/// Cosine distance 1 - a.b / (|a| |b|), clamped to [0, 2] so rounding never yields a negative
/// distance. A zero row is at distance 0 from another zero row and 1 from anything else (it has
/// no direction); NaN coordinates give NaN, which FPS never picks. Not separable: it always takes
/// the generic path.
struct CosineDistance {
  template <class Scalar>
  [[nodiscard]] Scalar operator()(RowView<Scalar> a, RowView<Scalar> b) const noexcept {
    Scalar dot = Scalar(0), aa = Scalar(0), bb = Scalar(0);
    for (std::ptrdiff_t k = 0; k < a.size(); ++k) {
      dot += a[k] * b[k];
      aa += a[k] * a[k];
      bb += b[k] * b[k];
    }
    if (aa != aa || bb != bb || dot != dot) return dot + aa + bb;  // NaN in, NaN out
    if (aa == Scalar(0) || bb == Scalar(0)) {
      return (aa == Scalar(0) && bb == Scalar(0)) ? Scalar(0) : Scalar(1);
    }
    // sqrt(aa * bb), not sqrt(aa) * sqrt(bb): sqrt(fl(x * x)) == x exactly, so d(a, a) == 0.
    const Scalar d = Scalar(1) - dot / std::sqrt(aa * bb);
    return d < Scalar(0) ? Scalar(0) : (d > Scalar(2) ? Scalar(2) : d);
  }
};

/// True when Metric declares the separable contract described at the top of this header.
template <class Metric, class = void>
struct is_separable_metric : std::false_type {};
template <class Metric>
struct is_separable_metric<Metric, std::enable_if_t<Metric::separable>> : std::true_type {};
template <class Metric>
inline constexpr bool is_separable_metric_v = is_separable_metric<Metric>::value;

/// True when a separable Metric's accumulate is exactly `acc + diff * diff` without fusion (it
/// declares `static constexpr bool sums_squared_differences = true`), so that a kernel may
/// evaluate it on vector types with the same rounding; user metrics need not declare it.
template <class Metric, class = void>
struct sums_squared_differences : std::false_type {};
template <class Metric>
struct sums_squared_differences<Metric, std::enable_if_t<Metric::sums_squared_differences>>
    : std::true_type {};
template <class Metric>
inline constexpr bool sums_squared_differences_v = sums_squared_differences<Metric>::value;

}  // namespace adapt3r::sampling
