// SPDX-License-Identifier: MIT
// NormalNoise: a small seeded N(0, 1) generator (xoshiro256** + Marsaglia's polar method) for DDIM's x_T.
#pragma once

#include <cmath>
#include <cstddef>
#include <cstdint>

#include "adapt3r/core/span.hpp"

namespace adapt3r::policy {

/// Standard-normal values from a 64-bit seed, allocation-free and reproducible.
///
/// Stream: the state is four words of splitmix64(seed) (so any seed, 0 included, is valid);
/// each uniform is the top 53 bits of xoshiro256** (Blackman & Vigna 2018) as a double in
/// [0, 1); pairs (u, v) mapped to [-1, 1)² are rejected until 0 < s = u² + v² < 1, and then
/// yield u·√(−2 ln s / s) and v·√(−2 ln s / s), used in that order (the second is kept for the
/// next call). Values are computed in double and rounded to Scalar, so float and double see
/// the same stream; libm's log/sqrt may differ by an ulp across platforms.
///
/// This is NOT torch.randn's stream: that one cannot be reproduced (heads.md §4.5). A policy
/// whose observation carries its own `noise` uses that instead.
/// Thread-safety: one generator per thread (fill() mutates the state).
class NormalNoise {
 public:
  explicit NormalNoise(std::uint64_t seed = 0) noexcept { reseed(seed); }

  /// Restarts the stream of `seed` (forgets a kept second value).
  void reseed(std::uint64_t seed) noexcept {
    std::uint64_t z = seed;
    for (auto& w : s_) w = splitmix64(z);
    has_spare_ = false;
  }

  /// Returns the next N(0, 1) value.
  [[nodiscard]] double next() noexcept {
    if (has_spare_) {
      has_spare_ = false;
      return spare_;
    }
    double u = 0, v = 0, s = 0;
    do {
      u = 2.0 * uniform() - 1.0;
      v = 2.0 * uniform() - 1.0;
      s = u * u + v * v;
    } while (s >= 1.0 || s == 0.0);
    const double f = std::sqrt(-2.0 * std::log(s) / s);
    spare_ = v * f;
    has_spare_ = true;
    return u * f;
  }

  /// Fills `out` with the next out.size() values. Never allocates.
  template <class Scalar>
  void fill(Span<Scalar> out) noexcept {
    for (auto& x : out) x = static_cast<Scalar>(next());
  }

 private:
  static std::uint64_t splitmix64(std::uint64_t& z) noexcept {
    std::uint64_t r = (z += 0x9E3779B97F4A7C15ull);
    r = (r ^ (r >> 30)) * 0xBF58476D1CE4E5B9ull;
    r = (r ^ (r >> 27)) * 0x94D049BB133111EBull;
    return r ^ (r >> 31);
  }
  static std::uint64_t rotl(std::uint64_t x, int k) noexcept { return (x << k) | (x >> (64 - k)); }
  std::uint64_t next_bits() noexcept {
    const std::uint64_t result = rotl(s_[1] * 5, 7) * 9;
    const std::uint64_t t = s_[1] << 17;
    s_[2] ^= s_[0];
    s_[3] ^= s_[1];
    s_[1] ^= s_[2];
    s_[0] ^= s_[3];
    s_[2] ^= t;
    s_[3] = rotl(s_[3], 45);
    return result;
  }
  double uniform() noexcept { return static_cast<double>(next_bits() >> 11) * 0x1.0p-53; }

  std::uint64_t s_[4] = {0, 0, 0, 0};
  double spare_ = 0;
  bool has_spare_ = false;
};

}  // namespace adapt3r::policy
