// SPDX-License-Identifier: MIT
// Test support: seeded random vectors and Span shorthands for std::vector.
#pragma once

#include <cstddef>
#include <random>
#include <vector>

#include "adapt3r/core/span.hpp"

namespace adapt3r::test {

/// n values uniform in [-1, 1) from `rng` (fixed seeds make failures replay).
template <class Scalar>
std::vector<Scalar> random_vector(std::size_t n, std::mt19937& rng) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<Scalar> v(n);
  for (auto& x : v) x = static_cast<Scalar>(u(rng));
  return v;
}

template <class T>
Span<const T> cspan(const std::vector<T>& v) {
  return {v.data(), v.size()};
}
template <class T>
Span<T> span(std::vector<T>& v) {
  return {v.data(), v.size()};
}

}  // namespace adapt3r::test
