// SPDX-License-Identifier: MIT
// FeatureLayout: how a [C, H, W] activation is stored between layers.
//
// planes (the default, PyTorch's NCHW): channel c's H·W values in a row, element (c, n) at
// [c·H·W + n] for n = y·W + x. panels: the N = H·W columns in panels of the GEMM's panel width
// P = GemmBlocking<Scalar>::NR, element (c, n) at [(n / P)·C·P + c·P + n % P] — for C ≤ KC the
// layout a prepacked right operand has, so a 1×1 convolution reads it without packing (the
// pack of 256 rows 4 KB apart was a quarter of a 256 → 64 convolution's time).
// padded: planes of (H + 2)·(W + 2) with a border of zeros, element (c, y, x) at
// [c·(H + 2)·(W + 2) + (y + 1)·(W + 2) + x + 1] — for a stride-1, pad-1 convolution the phase
// planes it would copy its input into (nn/detail/im2col.hpp), so it reads them in place.
//
// The values are the same in every layout, so a layer's result does not depend on it. Panels
// hold only what panels_fit() accepts (N a multiple of P): that layout has no padding.
// Like PackedMatrix, P depends on the target's vector width: a panels buffer is an internal of
// one build, not a file or wire format.
#pragma once

#include <cstddef>
#include <cstdint>

#include "adapt3r/compute/gemm.hpp"

namespace adapt3r::nn {

enum class FeatureLayout : std::uint8_t { planes, panels, padded };

/// Returns the elements a [C, H, W] activation takes in `layout`.
[[nodiscard]] constexpr std::ptrdiff_t layout_size(FeatureLayout layout, std::ptrdiff_t C,
                                                   std::ptrdiff_t H, std::ptrdiff_t W) noexcept {
  return layout == FeatureLayout::padded ? C * (H + 2) * (W + 2) : C * H * W;
}

/// Returns whether an activation of `hw` = H·W columns can be stored as panels.
template <class Scalar>
[[nodiscard]] constexpr bool panels_fit(std::ptrdiff_t hw) noexcept {
  return hw > 0 && hw % GemmBlocking<Scalar>::NR == 0;
}

}  // namespace adapt3r::nn
