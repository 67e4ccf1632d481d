// SPDX-License-Identifier: MIT
// Numerically stable softmax over a row, with an optional mask; never produces NaN.
#pragma once

#include <cmath>
#include <cstddef>
#include <limits>

#include "adapt3r/config.hpp"
#include "adapt3r/core/index.hpp"
#include "adapt3r/core/span.hpp"
#include "adapt3r/core/status.hpp"

namespace adapt3r::nn {

/// Writes out[i] = exp(x[i] - max) / Σ_j exp(x[j] - max) over the kept entries, 0 for the others.
/// `keep` (nullable, x.size() entries): true = the entry takes part (SDPA's boolean-mask
/// convention); a masked entry is what PyTorch gets from a -inf score: exactly 0.
/// @return Status::fully_masked when no entry is kept (out is all zeros, where PyTorch < 2.5
///         gives NaN), else Status::ok. In place (out == x) is allowed. Never allocates.
/// @pre out.size() == x.size()
template <class Scalar>
[[nodiscard]] inline Status softmax(Span<const Scalar> x, Span<Scalar> out,
                                    const bool* keep = nullptr) noexcept {
  ADAPT3R_ASSERT(out.size() == x.size(), "nn::softmax: out and x sizes differ");
  const std::size_t n = x.size();
  const Scalar* in = x.data();
  Scalar* o = out.data();
  Scalar max = -std::numeric_limits<Scalar>::infinity();
  bool any = false;
  for (std::size_t i = 0; i < n; ++i) {
    if (keep && !keep[i]) continue;
    any = true;
    if (in[i] > max) max = in[i];
  }
  if (!any) {
    for (std::size_t i = 0; i < n; ++i) o[i] = Scalar(0);
    return n == 0 ? Status::ok : Status::fully_masked;
  }
  Scalar sum = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const Scalar e = (keep && !keep[i]) ? Scalar(0) : std::exp(in[i] - max);
    o[i] = e;
    sum += e;
  }
  // As PyTorch's CPU kernel: one reciprocal, then a multiply per entry.
  const Scalar inv = Scalar(1) / sum;
  for (std::size_t i = 0; i < n; ++i) o[i] *= inv;
  return Status::ok;
}

/// Softmax of every row of a row-major [rows, cols] matrix (stride `ld`), in place.
/// `keep` (nullable) is [rows, cols] with stride `ld_keep`, or one shared row when ld_keep == 0.
/// @return Status::fully_masked if any row had no kept entry (those rows are zeros), else ok.
template <class Scalar>
[[nodiscard]] inline Status softmax_rows(Scalar* x, std::ptrdiff_t rows, std::ptrdiff_t cols,
                                         std::ptrdiff_t ld, const bool* keep = nullptr,
                                         std::ptrdiff_t ld_keep = 0) noexcept {
  Status status = Status::ok;
  const auto c = to_size(cols);
  for (std::ptrdiff_t r = 0; r < rows; ++r) {
    Scalar* row = x + r * ld;
    const Status s = softmax(Span<const Scalar>(row, c), Span<Scalar>(row, c),
                             keep ? keep + r * ld_keep : nullptr);
    if (s != Status::ok) status = s;
  }
  return status;
}

}  // namespace adapt3r::nn
