// SPDX-License-Identifier: MIT
// Average and max pooling over NCHW images (torch.nn.AvgPool2d with count_include_pad=True, and
// torch.nn.MaxPool2d; floor mode).
#pragma once

#include <algorithm>
#include <cstddef>
#include <limits>

#include "adapt3r/config.hpp"

namespace adapt3r::nn {

/// Window, stride and padding of a 2-D pool; stride 0 means "= kernel" (PyTorch's default).
/// The CLIP stem's average pool is {2, 2} (kernel 2, stride 2, no padding).
struct Pool2dOptions {
  int kernel = 2;
  int stride = 0;
  int padding = 0;
  [[nodiscard]] int effective_stride() const noexcept { return stride > 0 ? stride : kernel; }
  /// Returns the output extent for an input extent (floor mode, as PyTorch's default).
  [[nodiscard]] std::ptrdiff_t output_extent(std::ptrdiff_t in) const noexcept {
    return (in + 2 * padding - kernel) / effective_stride() + 1;
  }
  /// PyTorch's rules (kernel >= 1, padding <= kernel / 2) and an H×W input that fits the window.
  [[nodiscard]] bool fits(std::ptrdiff_t H, std::ptrdiff_t W) const noexcept {
    return kernel >= 1 && padding >= 0 && 2 * padding <= kernel && H + 2 * padding >= kernel &&
           W + 2 * padding >= kernel;
  }
};

/// y[c, oy, ox] = (Σ over the window, row-major from its top-left, of x) / kernel²; padded cells
/// count as zeros (count_include_pad=True). This is PyTorch's CPU order for contiguous NCHW
/// input, so float results match it bit for bit.
/// x is [planes, H, W] (planes = N·C), y is [planes, Ho, Wo] with Ho/Wo from output_extent().
/// @pre kernel >= 1, padding <= kernel / 2 (PyTorch's rule), H and W >= kernel - 2·padding.
template <class Scalar>
void avg_pool2d(const Scalar* x, std::ptrdiff_t planes, std::ptrdiff_t H, std::ptrdiff_t W,
                const Pool2dOptions& opt, Scalar* y) noexcept {
  ADAPT3R_ASSERT(opt.fits(H, W), "nn::avg_pool2d: invalid kernel/padding or input smaller than it");
  const std::ptrdiff_t k = opt.kernel, s = opt.effective_stride(), p = opt.padding;
  const std::ptrdiff_t Ho = opt.output_extent(H), Wo = opt.output_extent(W);
  const Scalar divisor = static_cast<Scalar>(k * k);
  for (std::ptrdiff_t c = 0; c < planes; ++c) {
    const Scalar* xp = x + c * H * W;
    Scalar* yp = y + c * Ho * Wo;
    for (std::ptrdiff_t oy = 0; oy < Ho; ++oy) {
      for (std::ptrdiff_t ox = 0; ox < Wo; ++ox) {
        Scalar sum = 0;
        for (std::ptrdiff_t ky = 0; ky < k; ++ky) {
          const std::ptrdiff_t iy = oy * s - p + ky;
          if (iy < 0 || iy >= H) continue;
          for (std::ptrdiff_t kx = 0; kx < k; ++kx) {
            const std::ptrdiff_t ix = ox * s - p + kx;
            if (ix < 0 || ix >= W) continue;
            sum += xp[iy * W + ix];
          }
        }
        yp[oy * Wo + ox] = sum / divisor;
      }
    }
  }
}

/// y[c, oy, ox] = max over the window of x, padded cells never winning (PyTorch pads with −∞);
/// a NaN in the window propagates, as in PyTorch. The torchvision ResNet stem's pool is
/// {3, 2, 1}. Same layout and output extent as avg_pool2d.
/// @pre kernel >= 1, padding <= kernel / 2, H and W >= kernel - 2·padding.
template <class Scalar>
void max_pool2d(const Scalar* x, std::ptrdiff_t planes, std::ptrdiff_t H, std::ptrdiff_t W,
                const Pool2dOptions& opt, Scalar* y) noexcept {
  ADAPT3R_ASSERT(opt.fits(H, W), "nn::max_pool2d: invalid kernel/padding or input smaller than it");
  const std::ptrdiff_t k = opt.kernel, s = opt.effective_stride(), p = opt.padding;
  const std::ptrdiff_t Ho = opt.output_extent(H), Wo = opt.output_extent(W);
  for (std::ptrdiff_t c = 0; c < planes; ++c) {
    const Scalar* xp = x + c * H * W;
    Scalar* yp = y + c * Ho * Wo;
    for (std::ptrdiff_t oy = 0; oy < Ho; ++oy) {
      const std::ptrdiff_t y0 = std::max<std::ptrdiff_t>(oy * s - p, 0);
      const std::ptrdiff_t y1 = std::min<std::ptrdiff_t>(oy * s - p + k, H);
      for (std::ptrdiff_t ox = 0; ox < Wo; ++ox) {
        const std::ptrdiff_t x0 = std::max<std::ptrdiff_t>(ox * s - p, 0);
        const std::ptrdiff_t x1 = std::min<std::ptrdiff_t>(ox * s - p + k, W);
        Scalar m = -std::numeric_limits<Scalar>::infinity();
        for (std::ptrdiff_t iy = y0; iy < y1; ++iy)
          for (std::ptrdiff_t ix = x0; ix < x1; ++ix) {
            const Scalar v = xp[iy * W + ix];
            if (!(v <= m) && m == m) m = v;  // takes a NaN, which then stays
          }
        yp[oy * Wo + ox] = m;
      }
    }
  }
}

}  // namespace adapt3r::nn
