// SPDX-License-Identifier: MIT
// How integer image values are divided into floats: CPU true division or the GPU's reciprocal product.
#pragma once

#include <cstdint>

namespace adapt3r {

/// How `value / divisor` is evaluated when converting raw images (u8 / 255, mm / 1000).
///
/// PyTorch evaluates `tensor / python_scalar` as a true division on CPU, but on CUDA as
/// `tensor * (1 / scalar)` with the reciprocal rounded to the tensor's type
/// (BinaryDivTrueKernel.cu). In float the two differ by one ulp for 126 of the 256 u8 values and
/// 38 850 of the 65 536 u16 values (tests/camera counts them). Pick the one the checkpoint's
/// reference run used; CPU is the default because the parity fixtures are generated on CPU.
enum class DivisionMode : std::uint8_t {
  true_division,       ///< value / divisor (PyTorch CPU). The default.
  reciprocal_product,  ///< value * Scalar(1 / divisor) (PyTorch CUDA)
};

namespace detail {
/// Returns value / divisor under `mode`; `reciprocal` must be Scalar(1) / divisor.
template <class Scalar>
[[nodiscard]] inline Scalar divide(Scalar value, Scalar divisor, Scalar reciprocal,
                                   DivisionMode mode) noexcept {
  return mode == DivisionMode::true_division ? value / divisor : value * reciprocal;
}
}  // namespace detail

}  // namespace adapt3r
