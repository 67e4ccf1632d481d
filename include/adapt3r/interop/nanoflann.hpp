// SPDX-License-Identifier: MIT
// nanoflann interop: its distance adaptors as farthest-point-sampling metrics, and our point
// views as a nanoflann dataset (kd-trees over our clouds).
//
// Optional (target adapt3r::nanoflann, built when CMake finds nanoflann; Debian: libnanoflann-dev):
// the core never includes this header, and the umbrella does not either. nanoflann stays out of
// the hot path on purpose (docs/sampling.md, "Why not nanoflann"): FPS keeps its own exact,
// allocation-free paths; this header lets a user bring nanoflann's metrics to FPS and build a
// kd-tree over a PointsView (e.g. the neighbourhood of the most-attended points) off the hot path.
//
//   sampling::FarthestPointSampler<float, interop::NanoflannSO3> fps(n, 4);  // FPS over rotations
//   interop::NanoflannCloud<float> cloud(view);                              // any PointsView
//   interop::NanoflannKdTree<float, 3> tree(3, cloud);   // nanoflann builds it here (allocates)
//   tree.knnSearch(query, k, indices, sq_dists);
#pragma once

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <nanoflann.hpp>

#include "adapt3r/core/index.hpp"
#include "adapt3r/sampling/point_view.hpp"

namespace adapt3r::interop {

namespace detail {
/// The row a distance adaptor reads as its second argument (adaptors only call kdtree_get_pt).
template <class Scalar>
struct NanoflannRow {
  sampling::RowView<Scalar> row;
  [[nodiscard]] Scalar kdtree_get_pt(std::size_t /*idx*/, std::size_t dim) const noexcept {
    return row[static_cast<std::ptrdiff_t>(dim)];
  }
};
}  // namespace detail

/// A nanoflann distance adaptor (L1_Adaptor, L2_Adaptor, L2_Simple_Adaptor, SO2_Adaptor,
/// SO3_Adaptor or one of the same shape) as a FarthestPointSampler metric: d(a, b) is the
/// adaptor's evalMetric(a, b) over the rows' columns, in nanoflann's own arithmetic (L2 is the
/// squared distance, as there; SO3 is squared L2 on quaternion components, as there; SO2 looks
/// at the last column only, an angle in [-pi, pi]).
///
/// Conventions: FPS needs a distance >= 0 and nanoflann's SO2 returns the signed wrapped
/// difference b - a, so every value is returned as its magnitude (a no-op for the others). The
/// adaptors read the first point through a pointer, so a row with a column stride other than 1
/// is copied to the stack first; that covers up to kMaxStridedColumns columns, and a longer
/// strided row gets NaN, which FPS never picks (`accepts` says beforehand). Not separable: FPS
/// runs its generic path (FpsPath::generic) with this metric.
template <template <class, class, class, class> class Adaptor>
struct NanoflannMetric {
  static constexpr std::ptrdiff_t kMaxStridedColumns = 64;

  /// Whether every row of `v` is within what the metric evaluates (see above).
  template <class Scalar>
  [[nodiscard]] static constexpr bool accepts(const sampling::PointsView<Scalar>& v) noexcept {
    return v.col_stride() == 1 || v.cols() <= kMaxStridedColumns;
  }

  template <class Scalar>
  [[nodiscard]] Scalar operator()(sampling::RowView<Scalar> a,
                                  sampling::RowView<Scalar> b) const noexcept {
    const detail::NanoflannRow<Scalar> source{b};
    const Adaptor<Scalar, detail::NanoflannRow<Scalar>, Scalar, std::size_t> distance(source);
    const auto n = to_size(a.size());
    if (n == 0) return Scalar(0);
    if (a.stride() == 1) return std::abs(distance.evalMetric(a.data(), 0, n));
    if (a.size() > kMaxStridedColumns) return std::numeric_limits<Scalar>::quiet_NaN();
    Scalar copy[kMaxStridedColumns];
    for (std::ptrdiff_t k = 0; k < a.size(); ++k) copy[k] = a[k];
    return std::abs(distance.evalMetric(copy, 0, n));
  }
};

using NanoflannL1 = NanoflannMetric<nanoflann::L1_Adaptor>;
using NanoflannL2 = NanoflannMetric<nanoflann::L2_Adaptor>;
using NanoflannL2Simple = NanoflannMetric<nanoflann::L2_Simple_Adaptor>;
using NanoflannSO2 = NanoflannMetric<nanoflann::SO2_Adaptor>;
using NanoflannSO3 = NanoflannMetric<nanoflann::SO3_Adaptor>;

/// A PointsView as a nanoflann dataset ("DatasetAdaptor"): point i, coordinate k is view(i, k),
/// whatever the view's strides (row-major, column-major Eigen, the first columns of a feature
/// matrix). Never copies; the viewed memory must outlive the dataset and any tree built on it.
template <class Scalar>
class NanoflannCloud {
 public:
  explicit constexpr NanoflannCloud(sampling::PointsView<Scalar> view) noexcept : view_(view) {}

  [[nodiscard]] constexpr const sampling::PointsView<Scalar>& view() const noexcept {
    return view_;
  }
  [[nodiscard]] std::size_t kdtree_get_point_count() const noexcept {
    return view_.rows() > 0 ? to_size(view_.rows()) : 0;
  }
  [[nodiscard]] Scalar kdtree_get_pt(std::size_t idx, std::size_t dim) const noexcept {
    return view_(static_cast<std::ptrdiff_t>(idx), static_cast<std::ptrdiff_t>(dim));
  }
  /// No precomputed bounding box: nanoflann computes it while building.
  template <class BBox>
  bool kdtree_get_bbox(BBox& /*bb*/) const noexcept {
    return false;
  }

 private:
  sampling::PointsView<Scalar> view_;
};

/// A nanoflann kd-tree over a NanoflannCloud, Euclidean (nanoflann's L2_Simple_Adaptor: squared
/// distances), `Dims` columns known at compile time or -1 (then pass the count to the
/// constructor). Building and searching are nanoflann's: they allocate and may throw.
template <class Scalar, int Dims = -1>
using NanoflannKdTree = nanoflann::KDTreeSingleIndexAdaptor<
    nanoflann::L2_Simple_Adaptor<Scalar, NanoflannCloud<Scalar>>, NanoflannCloud<Scalar>, Dims,
    std::uint32_t>;

}  // namespace adapt3r::interop
