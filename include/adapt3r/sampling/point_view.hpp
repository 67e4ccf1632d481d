// SPDX-License-Identifier: MIT
// PointsView / RowView: non-owning strided views of an [N, D] point or feature matrix.
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <type_traits>

#include "adapt3r/config.hpp"

namespace adapt3r::sampling {

/// One row of a PointsView: `size()` values `stride()` elements apart. Never owns.
template <class Scalar>
class RowView {
 public:
  constexpr RowView(const Scalar* data, std::ptrdiff_t size, std::ptrdiff_t stride) noexcept
      : data_(data), size_(size), stride_(stride) {}

  /// @pre 0 <= k < size()
  [[nodiscard]] constexpr Scalar operator[](std::ptrdiff_t k) const noexcept {
    return data_[k * stride_];
  }
  [[nodiscard]] constexpr std::ptrdiff_t size() const noexcept { return size_; }
  [[nodiscard]] constexpr std::ptrdiff_t stride() const noexcept { return stride_; }
  [[nodiscard]] constexpr const Scalar* data() const noexcept { return data_; }

 private:
  const Scalar* data_;
  std::ptrdiff_t size_;
  std::ptrdiff_t stride_;
};

/// A read-only view of `rows()` points with `cols()` coordinates each: element (i, k) is at
/// `data()[i * row_stride() + k * col_stride()]` (strides in elements, not bytes).
///
/// It covers every storage the samplers accept: a row-major [N, D] buffer (row_stride = D,
/// col_stride = 1), the first 30 columns of a row-major [N, 60] feature matrix (cols = 30,
/// row_stride = 60), a column-major Eigen matrix (row_stride = 1, col_stride = N), and any
/// Eigen::Map / Block / Ref with direct access (see `view_of`). The viewed memory must outlive
/// the view; the view never copies.
template <class Scalar>
class PointsView {
 public:
  constexpr PointsView() noexcept = default;
  constexpr PointsView(const Scalar* data, std::ptrdiff_t rows, std::ptrdiff_t cols,
                       std::ptrdiff_t row_stride, std::ptrdiff_t col_stride = 1) noexcept
      : data_(data), rows_(rows), cols_(cols), row_stride_(row_stride), col_stride_(col_stride) {}

  [[nodiscard]] constexpr const Scalar* data() const noexcept { return data_; }
  [[nodiscard]] constexpr std::ptrdiff_t rows() const noexcept { return rows_; }
  [[nodiscard]] constexpr std::ptrdiff_t cols() const noexcept { return cols_; }
  [[nodiscard]] constexpr std::ptrdiff_t row_stride() const noexcept { return row_stride_; }
  [[nodiscard]] constexpr std::ptrdiff_t col_stride() const noexcept { return col_stride_; }

  /// @pre 0 <= i < rows(), 0 <= k < cols()
  [[nodiscard]] constexpr Scalar operator()(std::ptrdiff_t i, std::ptrdiff_t k) const noexcept {
    return data_[i * row_stride_ + k * col_stride_];
  }
  /// @pre 0 <= i < rows()
  [[nodiscard]] constexpr RowView<Scalar> row(std::ptrdiff_t i) const noexcept {
    return RowView<Scalar>(data_ + i * row_stride_, cols_, col_stride_);
  }
  /// The same rows restricted to their first `k` columns. @pre 0 <= k <= cols()
  [[nodiscard]] constexpr PointsView left_cols(std::ptrdiff_t k) const noexcept {
    ADAPT3R_ASSERT(k >= 0 && k <= cols_, "PointsView::left_cols: k out of range");
    return PointsView(data_, rows_, k, row_stride_, col_stride_);
  }

 private:
  const Scalar* data_ = nullptr;
  std::ptrdiff_t rows_ = 0;
  std::ptrdiff_t cols_ = 0;
  std::ptrdiff_t row_stride_ = 0;
  std::ptrdiff_t col_stride_ = 1;
};

/// Returns a view of any Eigen expression with direct memory access (Matrix in either storage
/// order, Map with strides, Block such as `features.leftCols(30)`, Ref). Rows are points.
template <class Derived>
[[nodiscard]] PointsView<typename Derived::Scalar> view_of(
    const Eigen::DenseBase<Derived>& m) noexcept {
  static_assert((static_cast<unsigned>(Eigen::internal::traits<Derived>::Flags) &
                 Eigen::DirectAccessBit) != 0,
                "adapt3r::sampling::view_of: the Eigen expression must have direct memory access "
                "(a Matrix, Map, Block or Ref, not an arithmetic expression)");
  const Derived& d = m.derived();
  return PointsView<typename Derived::Scalar>(d.data(), d.rows(), d.cols(), d.rowStride(),
                                              d.colStride());
}

}  // namespace adapt3r::sampling
