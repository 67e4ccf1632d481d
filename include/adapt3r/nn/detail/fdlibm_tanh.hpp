// SPDX-License-Identifier: MIT
// float tanh, a vector register at a time, with the bits of fdlibm's tanhf (the one glibc 2.36,
// Debian 12, ships): BAKU's tanh-GELU spent ~40 % of its time in scalar libm calls.
#pragma once

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>

#include "adapt3r/config.hpp"

namespace adapt3r::nn::detail {

// fdlibm's tanhf is tanh(x) = 1 − 2/(expm1(2|x|) + 2) for |x| ≥ 1 and −t/(t + 2) with
// t = expm1(−2|x|) below, with expm1f its argument reduction x = k·ln2 + r, a degree-5 rational
// correction and a reconstruction chosen by k. Each step below is the same IEEE operation in the
// same order, so a lane's result is the scalar function's bit for bit (NaN payloads aside); the
// branches become per-lane selects, and only the argument domains tanh reaches are kept
// (expm1 of [2, 44) and of (−2, 0)). Contraction must stay off: one fused a·b + c changes bits.
#if defined(__GNUC__) || defined(__clang__)

// One machine register per vector (wider generic vectors change the ABI of the helpers).
#  if defined(__AVX512F__)
inline constexpr std::size_t kTanhVectorBytes = 64;
#  elif defined(__AVX__)
inline constexpr std::size_t kTanhVectorBytes = 32;
#  else
inline constexpr std::size_t kTanhVectorBytes = 16;
#  endif
inline constexpr std::size_t kTanhLanes = kTanhVectorBytes / sizeof(float);
typedef float TanhFloats __attribute__((vector_size(kTanhVectorBytes)));
typedef std::int32_t TanhInts __attribute__((vector_size(kTanhVectorBytes)));

/// out[i] = fdlibm tanhf(in[i]) for i < n; in and out may be the same array. Never allocates.
ADAPT3R_NO_FP_CONTRACT inline void fdlibm_tanh(const float* in, float* out,
                                               std::size_t n) noexcept {
  ADAPT3R_FP_CONTRACT_OFF_SCOPE
  using F = TanhFloats;
  using I = TanhInts;
  // Lane selects through the bits (a vector ?: is lowered lane by lane on some targets).
  const auto pick = [](I mask, F a, F b) noexcept {
    return reinterpret_cast<F>((mask & reinterpret_cast<I>(a)) | (~mask & reinterpret_cast<I>(b)));
  };
  const auto pick_int = [](I mask, I a, I b) noexcept { return (mask & a) | (~mask & b); };
  const F one = F{} + 1.0f;
  const F two = F{} + 2.0f;
  float tail[kTanhLanes] = {};
  for (std::size_t i = 0; i < n; i += kTanhLanes) {
    // The last partial vector goes through `tail`, so every load and store has a constant size.
    const std::size_t m = n - i < kTanhLanes ? n - i : kTanhLanes;
    if (m < kTanhLanes) std::memcpy(tail, in + i, m * sizeof(float));
    F x;
    std::memcpy(&x, m < kTanhLanes ? tail : in + i, sizeof x);
    const I bits = reinterpret_cast<I>(x);
    const I sign = bits & static_cast<std::int32_t>(0x80000000u);
    const I ix = bits & 0x7fffffff;  // the bits of |x|, so signed comparisons order them

    // tanh's cases: |x| < 2^-55 (and 0) return x, |x| ≥ 22 (and ±inf) ±1, NaN x + x.
    const I tiny_x = ix < 0x24000000;
    const I saturated = ix >= 0x41b00000;
    const I not_a_number = ix > 0x7f800000;
    const I at_least_one = ix >= 0x3f800000;
    // |x| on the lanes the formula serves, 0 elsewhere (keeps k's conversion in range).
    const F a = reinterpret_cast<F>(~saturated & ix);
    const F two_a = two * a;
    const F y = pick(at_least_one, two_a, -two_a);  // expm1's argument: 2|x| or −2|x|
    const I hy = reinterpret_cast<I>(two_a);        // the bits of |y|

    // expm1f's reduction: y = k·ln2 + (hi − lo). k from the rounded quotient for |y| ≥ 1.5·ln2,
    // −1 for 0.5·ln2 < |y| < 1.5·ln2 (only negative y get there), 0 below.
    const I far = hy >= 0x3f851592;
    const I mid = ~far & (hy > 0x3eb17218);
    const I reduced = far | mid;
    const F half_toward_y = pick(at_least_one, F{} + 0.5f, F{} - 0.5f);
    const I k_far = __builtin_convertvector(1.4426950216e+00f * y + half_toward_y, I);
    const I k = pick_int(far, k_far, pick_int(mid, I{} - 1, I{}));
    const F kf = __builtin_convertvector(k, F);
    const F ln2_hi = F{} + 6.9313812256e-01f;
    const F ln2_lo = F{} + 9.0580006145e-06f;
    const F hi = pick(far, y - kf * ln2_hi, y + ln2_hi);
    const F lo = pick(far, kf * ln2_lo, -ln2_lo);
    const F xr = pick(reduced, hi - lo, y);
    const F c = (hi - xr) - lo;

    // expm1(r) = r + r²/2 + r³·(…)/(…), fdlibm's rational correction e.
    const F hfx = 0.5f * xr;
    const F hxs = xr * hfx;
    const F r1 = one + hxs * (-3.3333335072e-02f +
                              hxs * (1.5873016091e-03f +
                                     hxs * (-7.9365076090e-05f +
                                            hxs * (4.0082177293e-06f + hxs * -2.0109921195e-07f))));
    const F t = 3.0f - r1 * hfx;
    const F e0 = hxs * ((r1 - t) / (6.0f - xr * t));
    const F e = ((xr * (e0 - c) - c) - hxs);

    // Reconstruction 2^k·(1 + expm1(r)) − 1 in fdlibm's forms for each range of k; the scaling
    // by 2^k adds k to the exponent field (k ≤ 64 and the mantissas stay normal here).
    const I k_exponent = k * (1 << 23);
    const F two_to_minus_k = reinterpret_cast<F>((127 - k) * (1 << 23));
    const F near_one = one - (e - xr);
    const F k_small = reinterpret_cast<F>(reinterpret_cast<I>(near_one) + k_exponent) - one;
    const F k_mid =
        reinterpret_cast<F>(reinterpret_cast<I>((one - two_to_minus_k) - (e - xr)) + k_exponent);
    const F k_high =
        reinterpret_cast<F>(reinterpret_cast<I>((xr - (e + two_to_minus_k)) + one) + k_exponent);
    F em = pick(k > 56, k_small, pick(k > 22, k_high, k_mid));
    em = pick(k < -1, k_small, em);
    em = pick(k == -1, 0.5f * (xr - e) - 0.5f, em);
    // fdlibm returns y itself for |y| < 2^-25; the k = 0 form gives those bits (all floats checked).
    em = pick(k == 0, xr - (xr * e0 - hxs), em);

    // One division for both forms: 2/(t + 2) or −t/(t + 2).
    const F q = pick(at_least_one, two, -em) / (em + two);
    F z = pick(at_least_one, one - q, q);
    z = pick(saturated, one, z);
    F result = reinterpret_cast<F>(reinterpret_cast<I>(z) ^ sign);
    result = pick(tiny_x, x, result);
    result = pick(not_a_number, x + x, result);
    std::memcpy(m < kTanhLanes ? tail : out + i, &result, sizeof result);
    if (m < kTanhLanes) std::memcpy(out + i, tail, m * sizeof(float));
  }
}

#else

/// Without GCC/clang vector types: the platform's tanhf (its bits, not fdlibm's where they differ).
inline void fdlibm_tanh(const float* in, float* out, std::size_t n) noexcept {
  for (std::size_t i = 0; i < n; ++i) out[i] = std::tanh(in[i]);
}
#endif

}  // namespace adapt3r::nn::detail
