// SPDX-License-Identifier: MIT
// Average and max pooling over NCHW images (torch.nn.AvgPool2d with count_include_pad=True, and
// torch.nn.MaxPool2d; floor mode).
#pragma once

#include <algorithm>
#include <cstddef>
#include <limits>

#include "adapt3r/compute/thread_pool.hpp"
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

namespace detail {
/// One plane of a 2×2, stride-2, unpadded average pool: avg_pool2d's sums in its order, with the
/// window known at compile time (the generic loop, reached through a pool's job, is not inlined
/// with constant options and ran 4× slower).
template <class Scalar>
void avg_pool_2x2(const Scalar* xp, std::ptrdiff_t W, Scalar* yp, std::ptrdiff_t Ho,
                  std::ptrdiff_t Wo) noexcept {
  for (std::ptrdiff_t oy = 0; oy < Ho; ++oy) {
    const Scalar* r0 = xp + 2 * oy * W;
    const Scalar* r1 = r0 + W;
    for (std::ptrdiff_t ox = 0; ox < Wo; ++ox) {
      Scalar sum = 0;
      sum += r0[2 * ox];
      sum += r0[2 * ox + 1];
      sum += r1[2 * ox];
      sum += r1[2 * ox + 1];
      yp[oy * Wo + ox] = sum / Scalar(4);
    }
  }
}
}  // namespace detail

/// y[c, oy, ox] = (Σ over the window, row-major from its top-left, of x) / kernel²; padded cells
/// count as zeros (count_include_pad=True). This is PyTorch's CPU order for contiguous NCHW
/// input, so float results match it bit for bit.
/// x is [planes, H, W] (planes = N·C), y is [planes, Ho, Wo] with Ho/Wo from output_extent();
/// with a pool, planes are split over its threads.
/// @pre kernel >= 1, padding <= kernel / 2 (PyTorch's rule), H and W >= kernel - 2·padding.
template <class Scalar>
void avg_pool2d(const Scalar* x, std::ptrdiff_t planes, std::ptrdiff_t H, std::ptrdiff_t W,
                const Pool2dOptions& opt, Scalar* y, ThreadPool* pool = nullptr) noexcept {
  ADAPT3R_ASSERT(opt.fits(H, W), "nn::avg_pool2d: invalid kernel/padding or input smaller than it");
  const std::ptrdiff_t k = opt.kernel, s = opt.effective_stride(), p = opt.padding;
  const std::ptrdiff_t Ho = opt.output_extent(H), Wo = opt.output_extent(W);
  const Scalar divisor = static_cast<Scalar>(k * k);
  auto run = [&](std::ptrdiff_t c0, std::ptrdiff_t c1) noexcept {
    for (std::ptrdiff_t c = c0; c < c1; ++c) {
      const Scalar* xp = x + c * H * W;
      Scalar* yp = y + c * Ho * Wo;
      if (k == 2 && s == 2 && p == 0) {  // the CLIP stem's pool, with the window as constants
        detail::avg_pool_2x2(xp, W, yp, Ho, Wo);
        continue;
      }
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
  };
  if (pool == nullptr || pool->threads() == 1 || planes < 2) {
    run(0, planes);
    return;
  }
  // Planes are independent: any split gives the same bits.
  pool->parallel_for(static_cast<std::size_t>(planes), [&](std::size_t c0, std::size_t c1) {
    run(static_cast<std::ptrdiff_t>(c0), static_cast<std::ptrdiff_t>(c1));
  });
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
