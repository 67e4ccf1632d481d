// SPDX-License-Identifier: MIT
// Implicit im2col: GEMM B operands for a convolution's patch matrix. Im2colOperand packs patches
// straight from an NCHW image; PhasePlanesOperand reads them in place from phase planes, the
// zero-padded image split by stride phase, where each patch row is NR consecutive values.
#pragma once

#include <algorithm>
#include <cstddef>
#include <cstring>

#include "adapt3r/compute/gemm.hpp"
#include "adapt3r/compute/workspace.hpp"
#include "adapt3r/config.hpp"
#include "adapt3r/core/index.hpp"

namespace adapt3r::nn::detail {

/// The geometry of a convolution input's phase planes: the zero-padded image
/// xp[c][Y][X] (Y = iy + pad_h, X = ix + pad_w) split by stride phase, plane (c, py, px) holding
/// xp[c][i·sh + py][j·sw + px] for i < rows, j < cols. Tap (ky, kx) of output (oy, ox) is then
/// plane (c, (ky·dh) % sh, (kx·dw) % sw) at (oy + ky·dh / sh, ox + kx·dw / sw): the taps of
/// consecutive outputs of one row are consecutive values, for any stride and dilation.
struct PhasePlanes {
  using gidx = std::ptrdiff_t;
  gidx C = 0, H = 0, W = 0, kh = 1, kw = 1, sh = 1, sw = 1, ph = 0, pw = 0, dh = 1, dw = 1;
  gidx Ho = 0, Wo = 0;
  gidx halo = 0;  ///< plane rows below an output row's own: (kh - 1)·dh / sh
  gidx cols = 0;  ///< plane columns: Wo + (kw - 1)·dw / sw

  PhasePlanes(gidx C_, gidx H_, gidx W_, gidx kh_, gidx kw_, gidx sh_, gidx sw_, gidx ph_, gidx pw_,
              gidx dh_, gidx dw_, gidx Ho_, gidx Wo_) noexcept
      : C(C_),
        H(H_),
        W(W_),
        kh(kh_),
        kw(kw_),
        sh(sh_),
        sw(sw_),
        ph(ph_),
        pw(pw_),
        dh(dh_),
        dw(dw_),
        Ho(Ho_),
        Wo(Wo_),
        halo((kh_ - 1) * dh_ / sh_),
        cols(Wo_ + (kw_ - 1) * dw_ / sw_) {}

  /// Whether NR-wide panels of the Ho·Wo outputs can be read in place: each panel lies in one
  /// output row, or rows follow each other without a gap (cols == Wo), and there is no partial
  /// panel.
  [[nodiscard]] bool panels_fit(gidx NR) const noexcept {
    return (Wo % NR == 0) || (cols == Wo && (Ho * Wo) % NR == 0);
  }
  /// Returns the elements of the planes of all channels for `out_rows` output rows.
  [[nodiscard]] gidx size(gidx out_rows) const noexcept {
    return C * sh * sw * (out_rows + halo) * cols;
  }

  /// Patch row k's channel and kernel tap: k = (c·kh + ky)·kw + kx.
  struct Tap {
    gidx c, ky, kx;
  };
  [[nodiscard]] Tap tap(gidx k) const noexcept {
    const gidx rem = k % (kh * kw);
    return {k / (kh * kw), rem / kw, rem % kw};
  }
  /// Steps t to the next patch row, in the patch matrix's (c, ky, kx) order.
  void advance(Tap& t) const noexcept {
    if (++t.kx == kw) {
      t.kx = 0;
      if (++t.ky == kh) {
        t.ky = 0;
        ++t.c;
      }
    }
  }

  /// Writes plane rows [i0, i0 + n) of every plane of x [C, H, W] into dst, laid out
  /// [C][sh][sw][n][cols].
  template <class Scalar>
  void fill(Scalar* dst, const Scalar* x, gidx i0, gidx n) const noexcept {
    for (gidx c = 0; c < C; ++c) {
      const Scalar* plane = x + c * H * W;
      for (gidx py = 0; py < sh; ++py) {
        for (gidx px = 0; px < sw; ++px) {
          Scalar* d = dst + ((c * sh + py) * sw + px) * n * cols;
          // Columns j with 0 <= ix = j·sw + px - pw < W come from the image, the rest are zeros.
          const gidx lo_num = pw - px, hi_num = W - 1 + pw - px;
          const gidx j_lo = lo_num <= 0 ? 0 : std::min<gidx>(cols, (lo_num + sw - 1) / sw);
          const gidx j_hi = hi_num < 0 ? 0 : std::max(j_lo, std::min<gidx>(cols, hi_num / sw + 1));
          for (gidx i = 0; i < n; ++i) {
            const gidx iy = (i0 + i) * sh + py - ph;
            Scalar* di = d + i * cols;
            if (iy < 0 || iy >= H) {
              for (gidx j = 0; j < cols; ++j) di[j] = Scalar(0);
              continue;
            }
            const Scalar* s = plane + iy * W + px - pw;
            for (gidx j = 0; j < j_lo; ++j) di[j] = Scalar(0);
            if (sw == 1) {
              std::memcpy(di + j_lo, s + j_lo, to_size(j_hi - j_lo) * sizeof(Scalar));
            } else if (sw == 2) {  // a constant stride vectorises (stem.conv1: 2 values per
              // iteration with the stride a variable, a fifth of the layer's time)
              for (gidx j = j_lo; j < j_hi; ++j) di[j] = s[j * 2];
            } else {
              for (gidx j = j_lo; j < j_hi; ++j) di[j] = s[j * sw];
            }
            for (gidx j = j_hi; j < cols; ++j) di[j] = Scalar(0);
          }
        }
      }
    }
  }
};

/// The [K = C·kh·kw, N = Ho·Wo] patch matrix of one image (one group's channels), k ordered
/// (c, ky, kx) as PyTorch's weight [Cout, C, kh, kw], n ordered (oy, ox). Packed panel by panel
/// into the GEMM's layout, so the patch matrix never exists in memory.
template <class Scalar, int NR>
struct Im2colOperand {
  static constexpr bool needs_scratch = true;
  static constexpr bool row_addressed = false;
  static constexpr int width = NR;
  using gidx = std::ptrdiff_t;
  const Scalar* x;  // first channel of the group, [C, H, W]
  PhasePlanes g;    // the convolution's geometry (no planes are built)

  const Scalar* block(Scalar* scratch, gidx k0, gidx kc, gidx x0, gidx xn) const noexcept {
    const gidx H = g.H, W = g.W, kh = g.kh, sh = g.sh, sw = g.sw, ph = g.ph, pw = g.pw, dh = g.dh,
               dw = g.dw, Ho = g.Ho, Wo = g.Wo;
    Scalar* dst = scratch;
    const gidx N = Ho * Wo;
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
      PhasePlanes::Tap t = g.tap(k0);
      for (gidx k = 0; k < kc; ++k, g.advance(t)) {
        const Scalar* plane = x + t.c * H * W;
        Scalar* d = dst + k * NR;
        const gidx oy_off = t.ky * dh, ox_off = t.kx * dw;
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
      }
      dst += kc * NR;
    }
    return scratch;
  }
};

/// The patch matrix ([K = C·kh·kw, N = Ho·Wo], k ordered (c, ky, kx), n ordered (oy, ox)) read in
/// place from phase planes (PhasePlanes) instead of being packed: row k of the NR-wide panel at
/// output n is NR consecutive values at panel(n) + offset(k). Each GEMM participant builds, in
/// its own scratch, the plane rows its outputs read (bind), so no participant reads another's
/// writes. The GEMM reads the values Im2colOperand would pack, so products are bitwise the same.
/// @pre g.panels_fit(NR).
template <class Scalar, int NR>
struct PhasePlanesOperand {
  static constexpr bool needs_scratch = true;
  static constexpr bool row_addressed = true;
  static constexpr int width = NR;
  using gidx = std::ptrdiff_t;
  const Scalar* x;  // first channel of the group, [C, H, W]
  PhasePlanes g;
  /// x is already its phase planes (a stride-1 convolution's input stored padded,
  /// nn::FeatureLayout::padded): bind copies nothing.
  bool prepadded = false;

  /// The planes of one participant's outputs: plane rows [row0, row0 + n) of every plane.
  struct View {
    const Scalar* planes;
    const PhasePlanes* g;
    gidx row0, n;

    /// off[k] = offset of patch row k0 + k, k < kc, from panel().
    void row_offsets(gidx* off, gidx k0, gidx kc) const noexcept {
      const gidx pitch = n * g->cols;
      PhasePlanes::Tap t = g->tap(k0);
      for (gidx k = 0; k < kc; ++k, g->advance(t)) {
        const gidx ry = t.ky * g->dh, rx = t.kx * g->dw;
        off[k] = ((t.c * g->sh + ry % g->sh) * g->sw + rx % g->sw) * pitch +
                 (ry / g->sh) * g->cols + rx / g->sw;
      }
    }
    /// Returns where the panel of outputs [q, q + NR) reads its first tap.
    [[nodiscard]] const Scalar* panel(gidx q) const noexcept {
      return planes + (q / g->Wo - row0) * g->cols + q % g->Wo;
    }
  };

  /// Returns the scratch elements one participant needs (the planes of every output row).
  [[nodiscard]] std::size_t scratch_count() const noexcept {
    return align_workspace(to_size(g.size(g.Ho)) * sizeof(Scalar)) / sizeof(Scalar);
  }
  /// Fills scratch with the plane rows that outputs [n0, n1) read and returns their view.
  [[nodiscard]] View bind(Scalar* scratch, gidx n0, gidx n1) const noexcept {
    if (prepadded) return View{x, &g, 0, g.Ho + g.halo};
    const gidx row0 = n0 / g.Wo, n = (n1 - 1) / g.Wo + 1 - row0 + g.halo;
    g.fill(scratch, x, row0, n);
    return View{scratch, &g, row0, n};
  }
};

}  // namespace adapt3r::nn::detail
