// SPDX-License-Identifier: MIT
// IEEE binary16 and bfloat16 conversions, bit-exact and portable (no F16C/NEON intrinsics).
//
// Rounding is round-to-nearest-even, as PyTorch's `.half()` / `.bfloat16()` on CPU and CUDA:
// subnormal halves are produced and read exactly, values above 65504 (after rounding) become
// inf, NaN stays NaN (quiet, sign kept).
#pragma once

#include <cstdint>
#include <cstring>

namespace adapt3r {

namespace detail {
[[nodiscard]] inline std::uint32_t float_bits(float f) noexcept {
  std::uint32_t u;
  std::memcpy(&u, &f, sizeof u);
  return u;
}
[[nodiscard]] inline float bits_float(std::uint32_t u) noexcept {
  float f;
  std::memcpy(&f, &u, sizeof f);
  return f;
}
}  // namespace detail

/// Returns the binary16 bit pattern nearest to `f` (ties to even).
[[nodiscard]] inline std::uint16_t float_to_half_bits(float f) noexcept {
  const std::uint32_t x = detail::float_bits(f);
  const std::uint32_t sign = (x >> 16) & 0x8000u;
  const std::uint32_t abs = x & 0x7fffffffu;
  if (abs >= 0x7f800000u) {  // inf or NaN
    const std::uint32_t mant = abs & 0x007fffffu;
    return static_cast<std::uint16_t>(sign | 0x7c00u | (mant ? (0x0200u | (mant >> 13)) : 0u));
  }
  if (abs >= 0x477ff000u) return static_cast<std::uint16_t>(sign | 0x7c00u);  // rounds to >= 65520
  if (abs < 0x38800000u) {  // below the smallest normal half (2^-14): subnormal or zero
    if (abs < 0x33000000u) return static_cast<std::uint16_t>(sign);  // below 2^-25: rounds to 0
    const std::uint32_t exp = abs >> 23;                             // 102..112
    const std::uint32_t mant = (abs & 0x007fffffu) | 0x00800000u;    // implicit bit
    const std::uint32_t shift = 126u - exp;                          // 14..24
    std::uint32_t h = mant >> shift;
    const std::uint32_t rem = mant & ((1u << shift) - 1u);
    const std::uint32_t half = 1u << (shift - 1u);
    if (rem > half || (rem == half && (h & 1u))) ++h;
    return static_cast<std::uint16_t>(sign | h);
  }
  // Normal: rebias the exponent (127 -> 15) and round the 13 dropped mantissa bits to even.
  std::uint32_t h = ((abs >> 13) - ((127u - 15u) << 10));
  const std::uint32_t rem = abs & 0x1fffu;
  if (rem > 0x1000u || (rem == 0x1000u && (h & 1u))) ++h;  // a carry into the exponent is correct
  return static_cast<std::uint16_t>(sign | h);
}

/// Returns the float value of the binary16 bit pattern `h` (exact).
[[nodiscard]] inline float half_bits_to_float(std::uint16_t h) noexcept {
  const std::uint32_t sign = (static_cast<std::uint32_t>(h) & 0x8000u) << 16;
  const std::uint32_t exp = (h >> 10) & 0x1fu;
  std::uint32_t mant = h & 0x3ffu;
  if (exp == 0x1fu) return detail::bits_float(sign | 0x7f800000u | (mant << 13));
  if (exp != 0) return detail::bits_float(sign | ((exp + 112u) << 23) | (mant << 13));
  if (mant == 0) return detail::bits_float(sign);
  // Subnormal half: normalise into a float.
  std::uint32_t e = 113u;
  while (!(mant & 0x400u)) {
    mant <<= 1;
    --e;
  }
  return detail::bits_float(sign | (e << 23) | ((mant & 0x3ffu) << 13));
}

/// Returns `f` rounded to the nearest binary16 value, as a float (PyTorch `x.half().float()`).
[[nodiscard]] inline float round_to_half(float f) noexcept {
  return half_bits_to_float(float_to_half_bits(f));
}

/// Returns the bfloat16 bit pattern nearest to `f` (ties to even; NaN stays a quiet NaN).
[[nodiscard]] inline std::uint16_t float_to_bfloat16_bits(float f) noexcept {
  const std::uint32_t x = detail::float_bits(f);
  if ((x & 0x7fffffffu) > 0x7f800000u) return static_cast<std::uint16_t>((x >> 16) | 0x0040u);
  const std::uint32_t rounding = 0x7fffu + ((x >> 16) & 1u);
  return static_cast<std::uint16_t>((x + rounding) >> 16);
}

/// Returns the float value of the bfloat16 bit pattern `b` (exact).
[[nodiscard]] inline float bfloat16_bits_to_float(std::uint16_t b) noexcept {
  return detail::bits_float(static_cast<std::uint32_t>(b) << 16);
}

}  // namespace adapt3r
