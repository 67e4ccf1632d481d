// SPDX-License-Identifier: MIT
// Implicit im2col: a GEMM B operand that packs convolution patches straight from an NCHW image.
#pragma once

#include <cstddef>
#include <cstring>

#include "adapt3r/compute/gemm.hpp"
#include "adapt3r/config.hpp"
#include "adapt3r/core/index.hpp"

namespace adapt3r::nn::detail {

/// The [K = C·kh·kw, N = Ho·Wo] patch matrix of one image (one group's channels), k ordered
/// (c, ky, kx) as PyTorch's weight [Cout, C, kh, kw], n ordered (oy, ox). Packed panel by panel
/// into the GEMM's layout, so the patch matrix never exists in memory.
template <class Scalar, int NR>
struct Im2colOperand {
  static constexpr bool needs_scratch = true;
  static constexpr int width = NR;
  using gidx = std::ptrdiff_t;
  const Scalar* x;  // first channel of the group, [C, H, W]
  gidx H, W, kh, kw, sh, sw, ph, pw, dh, dw, Ho, Wo;

  const Scalar* block(Scalar* scratch, gidx k0, gidx kc, gidx x0, gidx xn) const noexcept {
    Scalar* dst = scratch;
    const gidx N = Ho * Wo, khw = kh * kw;
    for (gidx p0 = x0; p0 < x0 + xn; p0 += NR) {
      gidx iy0[NR], ix0[NR];
      for (int r = 0; r < NR; ++r) {
        const gidx n = p0 + r;
        if (n < N) {
          iy0[r] = (n / Wo) * sh - ph;
          ix0[r] = (n % Wo) * sw - pw;
        } else {  // past the last position: a row that is always out of bounds reads zeros
          iy0[r] = -(H + kh * dh + 1);
          ix0[r] = 0;
        }
      }
      // A panel within one output row with unit stride reads NR contiguous input pixels.
      const bool one_row = sw == 1 && p0 + NR <= N && (p0 % Wo) + NR <= Wo;
      gidx c = k0 / khw, rem = k0 % khw, ky = rem / kw, kx = rem % kw;
      for (gidx k = 0; k < kc; ++k) {
        const Scalar* plane = x + c * H * W;
        Scalar* d = dst + k * NR;
        const gidx oy_off = ky * dh, ox_off = kx * dw;
        if (one_row) {
          const gidx iy = iy0[0] + oy_off, ix = ix0[0] + ox_off;
          if (iy < 0 || iy >= H) {
            for (int r = 0; r < NR; ++r) d[r] = Scalar(0);
          } else if (ix >= 0 && ix + NR <= W) {
            const Scalar* s = plane + iy * W + ix;
            for (int r = 0; r < NR; ++r) d[r] = s[r];
          } else {  // the row crosses the left or right padding: zeros, a copy, zeros
            const Scalar* s = plane + iy * W;
            const int lo = static_cast<int>(ix < 0 ? (-ix < NR ? -ix : NR) : 0);
            const int hi = static_cast<int>(W - ix < NR ? (W - ix > lo ? W - ix : lo) : NR);
            for (int r = 0; r < lo; ++r) d[r] = Scalar(0);
            if (hi > lo) std::memcpy(d + lo, s + ix + lo, to_size(hi - lo) * sizeof(Scalar));
            for (int r = hi; r < NR; ++r) d[r] = Scalar(0);
          }
        } else {
          for (int r = 0; r < NR; ++r) {
            const gidx iy = iy0[r] + oy_off, ix = ix0[r] + ox_off;
            d[r] = (iy >= 0 && iy < H && ix >= 0 && ix < W) ? plane[iy * W + ix] : Scalar(0);
          }
        }
        if (++kx == kw) {
          kx = 0;
          if (++ky == kh) {
            ky = 0;
            ++c;
          }
        }
      }
      dst += kc * NR;
    }
    return scratch;
  }
};

}  // namespace adapt3r::nn::detail
