// SPDX-License-Identifier: MIT
// Finite-value helpers: the checks behind "no NaN leaks out", and the exact text of a number for
// load errors that quote a value.
#pragma once

#include <cmath>
#include <cstddef>
#include <cstdio>
#include <string>
#include <type_traits>

#include "adapt3r/core/index.hpp"
#include "adapt3r/core/span.hpp"

namespace adapt3r {

/// True when every one of the n values is finite (no NaN, no ±inf). @pre n >= 0
template <class T, class Count>
[[nodiscard]] bool all_finite(const T* v, Count n) noexcept {
  static_assert(std::is_integral_v<Count>, "all_finite: the count is an integer");
  bool ok = true;
  // No early exit: the loop vectorises, and the hot paths call it on short token vectors.
  for (std::size_t i = 0; i < to_size(n); ++i) ok = ok && std::isfinite(v[i]);
  return ok;
}
template <class T>
[[nodiscard]] bool all_finite(Span<T> v) noexcept {
  return all_finite(v.data(), v.size());
}

/// Returns true if every value is finite; otherwise zeroes them all (the fallback the hot paths
/// document for a non-finite result).
template <class T, class Count>
[[nodiscard]] bool finite_or_zero(T* x, Count n) noexcept {
  if (all_finite(x, n)) return true;
  for (std::size_t i = 0; i < to_size(n); ++i) x[i] = T(0);
  return false;
}

/// A number as text that reads back to the same value ("1.7451306e-38", "-inf", "nan"), for
/// error messages: std::to_string's fixed six decimals print small limits as 0.000000.
[[nodiscard]] inline std::string exact_text(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  return buf;
}
[[nodiscard]] inline std::string exact_text(float v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.9g", static_cast<double>(v));
  return buf;
}

}  // namespace adapt3r
