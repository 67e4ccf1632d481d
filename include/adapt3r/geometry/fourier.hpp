// SPDX-License-Identifier: MIT
// Fourier (NeRF) positional encoding of 3D points into a caller buffer.
#pragma once

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <type_traits>

#include "adapt3r/config.hpp"
#include "adapt3r/core/float16.hpp"
#include "adapt3r/core/index.hpp"
#include "adapt3r/core/span.hpp"
#include "adapt3r/core/status.hpp"

namespace adapt3r {

namespace detail {
/// Returns 2^k exactly for 0 <= k < 127, built from its bit pattern (vectorises, unlike ldexp).
template <class Scalar>
[[nodiscard]] inline Scalar power_of_two(std::size_t k) noexcept {
  if constexpr (std::is_same_v<Scalar, float>) {
    return bits_float(static_cast<std::uint32_t>(127u + k) << 23);
  } else {
    return static_cast<Scalar>(bits_float(static_cast<std::uint32_t>(127u + k) << 23));
  }
}
}  // namespace detail

/// Which frequencies multiply the coordinate.
enum class FourierVariant : std::uint8_t {
  /// a_k = 2^k * p, k = 0..L-1, no pi: the reference's NeRFSinusoidalPosEmb (the default).
  reference,
  /// a_k = (2^k * pi) * p: the paper's formula (NeRF's). Not what trained checkpoints saw.
  paper,
};

/// Fourier encoding settings: 6 * num_frequencies outputs per point.
struct FourierEncoding {
  int num_frequencies = 10;  ///< L; the reference uses hidden_dim / 6 (10 for hidden_dim 60)
  FourierVariant variant = FourierVariant::reference;

  [[nodiscard]] std::size_t output_dim() const noexcept {
    return num_frequencies > 0 ? to_size(6 * num_frequencies) : 0;
  }
};

/// Encodes each point of the packed xyz array `points` into 6L values, the reference's layout:
/// out[k * 6L + c * 2L + s * L + f] = (s == 0 ? sin : cos)(a_f(p_c)) for axis c = x, y, z.
/// That is, per axis [sin x L, cos x L], x then y then z. Arguments reach 2^(L-1) * |p| (and
/// more for masked points, which sit at the hand frame's view of the world origin), so this uses
/// std::sin/std::cos with their full range reduction (glibc: within 1 ulp), no approximations.
/// @return ok; non_finite_input if a coordinate is NaN/inf or an argument overflows (those
///         values are written as 0);
///         invalid_argument if num_frequencies is outside [1, 60] or a size does not match
///         (nothing written).
template <class Scalar>
[[nodiscard]] ADAPT3R_NO_FP_CONTRACT Status fourier_encode(
    Span<const Scalar> points, Span<Scalar> out, const FourierEncoding& encoding = {}) noexcept {
  ADAPT3R_FP_CONTRACT_OFF_SCOPE
  const int L = encoding.num_frequencies;
  if (L < 1 || L > 60 || points.size() % 3 != 0 ||
      out.size() != points.size() / 3 * encoding.output_dim())
    return Status::invalid_argument;
  const Scalar pi = Scalar(3.14159265358979323846);
  const std::size_t Ls = to_size(L);
  const bool paper = encoding.variant == FourierVariant::paper;
  bool all_finite = true;
  Scalar* o = out.data();
  for (std::size_t i = 0; i < points.size(); ++i, o += 2 * Ls) {
    const Scalar p = points[i];
    if (!std::isfinite(p)) {
      all_finite = false;
      for (std::size_t f = 0; f < 2 * Ls; ++f) o[f] = Scalar(0);
      continue;
    }
    // a_f = 2^f * p (exact: a power-of-two scaling) or (2^f * pi) * p, each rounded to Scalar.
    const auto arg = [&](std::size_t f) {
      const Scalar freq = detail::power_of_two<Scalar>(f);
      return paper ? (freq * pi) * p : freq * p;
    };
    for (std::size_t f = 0; f < Ls; ++f) {
      const Scalar a = arg(f);
      const bool finite = std::isfinite(a);  // 2^f * p overflows for |p| near the float maximum
      all_finite = all_finite && finite;
      o[f] = finite ? std::sin(a) : Scalar(0);
      o[Ls + f] = finite ? std::cos(a) : Scalar(0);
    }
  }
  return all_finite ? Status::ok : Status::non_finite_input;
}

}  // namespace adapt3r
