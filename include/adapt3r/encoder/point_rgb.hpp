// SPDX-License-Identifier: MIT
// Per-point RGB (`do_rgb`, configs.md §3): the [0, 1] image that feeds the backbone, before the
// CLIP normalisation, resized bilinearly to the feature grid and read at the sampled points.
#pragma once

#include <cmath>
#include <cstddef>
#include <cstdint>

#include "adapt3r/camera/division.hpp"
#include "adapt3r/config.hpp"
#include "adapt3r/core/index.hpp"
#include "adapt3r/core/span.hpp"
#include "adapt3r/core/status.hpp"
#include "adapt3r/geometry/resize.hpp"

namespace adapt3r::encoder {

/// Writes, for each sampled point m, the RGB of its feature cell into out[m·stride + 0..2]:
/// point index i (camera-major over the feature grid: i = cam·h·w + row·w + col, as the cloud is
/// flattened) reads the u8 image `rgb_hwc` [n_cam, H, W, 3] as u8/255 (`division`: CPU or GPU
/// `/255`), bilinearly resized to h×w; a point outside the crops (keep[i] == 0) gets zeros, as
/// the reference zeroes the colours with the crop mask before gathering them.
/// @return ok; invalid_argument if a size does not match; index_out_of_range if an index is not
///   a point of the cloud (nothing is written past `out` in either case).
template <class Scalar>
[[nodiscard]] Status point_rgb(Span<const std::uint8_t> rgb_hwc, std::ptrdiff_t n_cam,
                               std::ptrdiff_t H, std::ptrdiff_t W, std::ptrdiff_t h,
                               std::ptrdiff_t w, Span<const std::int64_t> indices,
                               Span<const std::uint8_t> keep, Span<Scalar> out,
                               std::ptrdiff_t stride,
                               DivisionMode division = DivisionMode::true_division) noexcept {
  ADAPT3R_FP_CONTRACT_OFF_SCOPE
  const std::ptrdiff_t N = n_cam * h * w, M = static_cast<std::ptrdiff_t>(indices.size());
  if (n_cam <= 0 || H <= 0 || W <= 0 || h <= 0 || w <= 0 || stride < 3 ||
      rgb_hwc.size() != to_size(n_cam * H * W * 3) || keep.size() != to_size(N) ||
      (M > 0 && out.size() < to_size((M - 1) * stride + 3)))
    return Status::invalid_argument;
  const Scalar divisor = Scalar(255), reciprocal = Scalar(1) / divisor;
  const auto unit = [&](std::uint8_t v) noexcept {
    return division == DivisionMode::true_division ? static_cast<Scalar>(v) / divisor
                                                   : static_cast<Scalar>(v) * reciprocal;
  };
  for (std::ptrdiff_t m = 0; m < M; ++m) {
    const std::int64_t i = indices[to_size(m)];
    if (i < 0 || i >= N) return Status::index_out_of_range;
    Scalar* dst = out.data() + m * stride;
    if (!keep[to_size(i)]) {
      dst[0] = dst[1] = dst[2] = Scalar(0);
      continue;
    }
    const std::ptrdiff_t cam = static_cast<std::ptrdiff_t>(i) / (h * w);
    const std::ptrdiff_t cell = static_cast<std::ptrdiff_t>(i) % (h * w);
    const BilinearTap<Scalar> ty = BilinearTap<Scalar>::at(cell / w, H, h);
    const BilinearTap<Scalar> tx = BilinearTap<Scalar>::at(cell % w, W, w);
    const std::uint8_t* img = rgb_hwc.data() + to_size(cam * H * W * 3);
    for (std::ptrdiff_t ch = 0; ch < 3; ++ch) {
      const auto px = [&](std::ptrdiff_t y, std::ptrdiff_t x) noexcept {
        return unit(img[to_size((y * W + x) * 3 + ch)]);
      };
      // torch's order: each row blended along x, then the two rows along y.
      const Scalar r0 = tx.l0 * px(ty.i0, tx.i0) + tx.l1 * px(ty.i0, tx.i1);
      const Scalar r1 = tx.l0 * px(ty.i1, tx.i0) + tx.l1 * px(ty.i1, tx.i1);
      dst[ch] = ty.l0 * r0 + ty.l1 * r1;
    }
  }
  return Status::ok;
}

}  // namespace adapt3r::encoder
