// SPDX-License-Identifier: MIT
// Nearest resize of organized grids (point maps, masks) picking the pixels PyTorch's F.interpolate
// picks, and the taps of its bilinear resize.
#pragma once

#include <cmath>
#include <cstddef>
#include <cstdint>

#include "adapt3r/config.hpp"
#include "adapt3r/core/span.hpp"
#include "adapt3r/core/status.hpp"

namespace adapt3r {

/// Which source pixel a nearest resize reads for output index i (in -> out samples per axis).
enum class NearestRule : std::uint8_t {
  /// PyTorch `F.interpolate(mode='nearest')`: min(floor(i * s), in - 1) with s = float(in) / out
  /// computed in float, so at 128 -> 32 the top-left pixel of each 4x4 block (4i). The reference's
  /// rule, and the default.
  floor,
  /// PyTorch `mode='nearest-exact'`: min(floor((i + 0.5) * s), in - 1), the pixel under the output
  /// pixel's centre (4i + 2 at 128 -> 32).
  centred,
};

/// Returns the source index of output index `dst` for an axis of `in` -> `out` samples,
/// reproducing PyTorch's CPU arithmetic (float scale, including its exact-size shortcuts).
/// @pre in > 0, out > 0, dst < out
[[nodiscard]] inline std::size_t nearest_source_index(
    std::size_t dst, std::size_t in, std::size_t out,
    NearestRule rule = NearestRule::floor) noexcept {
  const float scale = static_cast<float>(in) / static_cast<float>(out);
  std::size_t src;
  if (rule == NearestRule::floor) {
    if (out == in) return dst;  // PyTorch's shortcuts; they agree with the formula's intent
    if (out == 2 * in) return dst >> 1;
    src = static_cast<std::size_t>(std::floor(static_cast<float>(dst) * scale));
  } else {
    // (dst + 0.5) * scale is evaluated in double and then rounded to float, as floorf's
    // argument is in PyTorch's source.
    const double centre = (static_cast<double>(dst) + 0.5) * static_cast<double>(scale);
    src = static_cast<std::size_t>(std::floor(static_cast<float>(centre)));
  }
  return src < in - 1 ? src : in - 1;
}

/// Resizes `n_images` grids of in_h x in_w cells with `channels` values per cell (row-major,
/// channel fastest: [n, h, w, c]) to out_h x out_w by nearest sampling under `rule`:
/// dst[n][i][j] = src[n][nearest(i, in_h)][nearest(j, in_w)]. Works for point maps and masks.
/// @return ok, or invalid_argument if a size is zero or a buffer size does not match (nothing written).
template <class T>
[[nodiscard]] Status resize_nearest(Span<const T> src, std::size_t n_images, std::size_t in_h,
                                    std::size_t in_w, std::size_t channels, Span<T> dst,
                                    std::size_t out_h, std::size_t out_w,
                                    NearestRule rule = NearestRule::floor) noexcept {
  if (n_images == 0 || in_h == 0 || in_w == 0 || channels == 0 || out_h == 0 || out_w == 0)
    return Status::invalid_argument;
  if (src.size() != n_images * in_h * in_w * channels ||
      dst.size() != n_images * out_h * out_w * channels)
    return Status::invalid_argument;
  const T* s = src.data();
  T* d = dst.data();
  for (std::size_t n = 0; n < n_images; ++n) {
    const T* image = s + n * in_h * in_w * channels;
    for (std::size_t i = 0; i < out_h; ++i) {
      const T* row = image + nearest_source_index(i, in_h, out_h, rule) * in_w * channels;
      for (std::size_t j = 0; j < out_w; ++j) {
        const T* cell = row + nearest_source_index(j, in_w, out_w, rule) * channels;
        for (std::size_t c = 0; c < channels; ++c) *d++ = cell[c];
      }
    }
  }
  return Status::ok;
}

/// One axis of torch's bilinear resize with align_corners=False and no antialiasing
/// (F.interpolate, upsample_bilinear2d): output cell `dst` reads source cells i0 and i1 with
/// weights l0 and l1, from src = max((dst + 0.5)·in/out − 0.5, 0) in Scalar.
template <class Scalar>
struct BilinearTap {
  std::ptrdiff_t i0 = 0, i1 = 0;
  Scalar l0 = 1, l1 = 0;

  [[nodiscard]] static BilinearTap at(std::ptrdiff_t dst, std::ptrdiff_t in,
                                      std::ptrdiff_t out) noexcept {
    ADAPT3R_FP_CONTRACT_OFF_SCOPE
    const Scalar scale = static_cast<Scalar>(in) / static_cast<Scalar>(out);
    Scalar src = scale * (static_cast<Scalar>(dst) + Scalar(0.5)) - Scalar(0.5);
    if (src < Scalar(0)) src = Scalar(0);
    BilinearTap t;
    t.i0 = static_cast<std::ptrdiff_t>(src);  // src >= 0: truncation is the floor
    t.i1 = t.i0 + 1 < in ? t.i0 + 1 : in - 1;
    t.l1 = src - static_cast<Scalar>(t.i0);
    t.l0 = Scalar(1) - t.l1;
    return t;
  }
};

}  // namespace adapt3r
