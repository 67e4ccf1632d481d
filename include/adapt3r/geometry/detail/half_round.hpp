// SPDX-License-Identifier: MIT
// A branch-light float -> binary16 -> float rounding for the fp16 deprojection's inner loop.
#pragma once

#include <cstdint>

#include "adapt3r/core/float16.hpp"

namespace adapt3r::detail {

/// Returns round_to_half(f) (core/float16.hpp) bit for bit: f rounded to the nearest binary16
/// value, ties to even, as a float; |f| >= 65520 gives +-inf and NaN stays NaN. Cheaper than the
/// general conversion because it never builds the 16-bit pattern (tests/geometry compare the two
/// on every exponent and rounding boundary).
[[nodiscard]] inline float round_to_half_fast(float f) noexcept {
  const std::uint32_t b = float_bits(f);
  const std::uint32_t sign = b & 0x80000000u;
  const std::uint32_t a = b ^ sign;
  // Normal binary16 range: round away the 13 low mantissa bits to even; a carry into the
  // exponent is the correct result.
  const std::uint32_t normal = (a + 0x0fffu + ((a >> 13) & 1u)) & ~std::uint32_t{0x1fffu};
  // |f| < 2^-14: the binary16 quantum is 2^-24, the float ulp of [0.5, 1), so adding and
  // removing 0.5 rounds |f| to a multiple of 2^-24 with ties to even (0.5 is an even multiple).
  const std::uint32_t subnormal = float_bits((bits_float(a) + 0.5f) - 0.5f);
  // Rounds to >= 65520 (inf), or is inf / NaN (quieted, payload cut as the 16-bit round trip does).
  const std::uint32_t special =
      a > 0x7f800000u ? ((a | 0x00400000u) & ~std::uint32_t{0x1fffu}) : 0x7f800000u;
  // Selects, not branches, so that loops calling this can be vectorised.
  const std::uint32_t r = a < 0x38800000u ? subnormal : (a >= 0x477ff000u ? special : normal);
  return bits_float(r | sign);
}

}  // namespace adapt3r::detail
