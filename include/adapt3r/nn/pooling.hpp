// SPDX-License-Identifier: MIT
// Average pooling over NCHW images (torch.nn.AvgPool2d, count_include_pad=True, floor mode).
#pragma once

#include <cstddef>

#include "adapt3r/config.hpp"

namespace adapt3r::nn {

/// Window, stride and zero padding of a 2-D average pool; stride 0 means "= kernel" (PyTorch's
/// default). The CLIP stem's pool is {2, 2} (kernel 2, stride 2, no padding).
struct AvgPool2dOptions {
  int kernel = 2;
  int stride = 0;
  int padding = 0;
  [[nodiscard]] int effective_stride() const noexcept { return stride > 0 ? stride : kernel; }
  /// Returns the output extent for an input extent (floor mode, as PyTorch's default).
  [[nodiscard]] std::ptrdiff_t output_extent(std::ptrdiff_t in) const noexcept {
    return (in + 2 * padding - kernel) / effective_stride() + 1;
  }
};

/// y[c, oy, ox] = (Σ over the window, row-major from its top-left, of x) / kernel²; padded cells
/// count as zeros (count_include_pad=True). This is PyTorch's CPU order for contiguous NCHW
/// input, so float results match it bit for bit.
/// x is [planes, H, W] (planes = N·C), y is [planes, Ho, Wo] with Ho/Wo from output_extent().
/// @pre kernel >= 1, padding <= kernel / 2 (PyTorch's rule), H and W >= kernel - 2·padding.
template <class Scalar>
void avg_pool2d(const Scalar* x, std::ptrdiff_t planes, std::ptrdiff_t H, std::ptrdiff_t W,
                const AvgPool2dOptions& opt, Scalar* y) noexcept {
  ADAPT3R_ASSERT(opt.kernel >= 1 && opt.padding >= 0 && 2 * opt.padding <= opt.kernel,
                 "nn::avg_pool2d: invalid kernel/padding");
  const std::ptrdiff_t k = opt.kernel, s = opt.effective_stride(), p = opt.padding;
  const std::ptrdiff_t Ho = opt.output_extent(H), Wo = opt.output_extent(W);
  ADAPT3R_ASSERT(Ho >= 1 && Wo >= 1, "nn::avg_pool2d: input smaller than the window");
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

}  // namespace adapt3r::nn
