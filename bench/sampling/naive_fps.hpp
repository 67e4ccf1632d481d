// SPDX-License-Identifier: MIT
// naive_fps: the plain scalar DGL loop that every FPS figure is compared with.
//
// One point at a time, same semantics (first pass assigns, strict >, lowest index) and the same
// no-FMA rule as the library.
#pragma once

#include <cstddef>
#include <cstdint>

#include "adapt3r/config.hpp"

namespace fps_bench {

/// FPS of `count` samples over rows of `points` (row i, column k at points[i * stride + k]),
/// first `dims` columns; `dist` is caller scratch of n entries.
template <class Scalar>
ADAPT3R_NO_FP_CONTRACT void naive_fps(const Scalar* points, std::ptrdiff_t n, std::ptrdiff_t dims,
                                      std::ptrdiff_t stride, std::ptrdiff_t count,
                                      std::ptrdiff_t start, std::int64_t* out, Scalar* dist) {
  ADAPT3R_FP_CONTRACT_OFF_SCOPE
  if (count <= 0) return;
  out[0] = start;
  for (std::ptrdiff_t i = 0; i + 1 < count; ++i) {
    const Scalar* s = points + out[i] * stride;
    std::ptrdiff_t best_j = 0;
    Scalar best_d = Scalar(-1);
    for (std::ptrdiff_t j = 0; j < n; ++j) {
      const Scalar* p = points + j * stride;
      Scalar d = Scalar(0);
      for (std::ptrdiff_t k = 0; k < dims; ++k) {
        const Scalar t = p[k] - s[k];
        d += t * t;
      }
      if (i == 0 || dist[j] > d) dist[j] = d;
      if (dist[j] > best_d) {
        best_d = dist[j];
        best_j = j;
      }
    }
    out[i + 1] = best_j;
  }
}

}  // namespace fps_bench
