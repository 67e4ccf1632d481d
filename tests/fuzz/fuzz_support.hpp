// SPDX-License-Identifier: MIT
// Shared by the libFuzzer targets: an invariant check that aborts (so libFuzzer saves the input).
#pragma once

#include <cmath>
#include <cstddef>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "adapt3r/core/finite.hpp"
#include "adapt3r/core/result.hpp"

namespace adapt3r_fuzz {

/// Aborts with `what` on stderr when an invariant does not hold (an assert that survives NDEBUG).
inline void require(bool cond, const char* what) {
  if (cond) return;
  std::fprintf(stderr, "fuzz invariant violated: %s\n", what);
  std::abort();
}

/// ADAPT3R_FUZZ_TRACE=1 in the environment: the targets print why a module did not load (to check
/// that a seed reaches the code it was written for, e.g. `fuzz_model_file seed.safetensors`).
inline void trace(const char* what, const std::string& detail) {
  static const bool on = std::getenv("ADAPT3R_FUZZ_TRACE") != nullptr;
  if (on) std::fprintf(stderr, "trace: %s: %s\n", what, detail.c_str());
}

/// An error must say what went wrong: a non-empty message.
inline void require_error(const adapt3r::Error& e, const char* what) {
  require(!e.message.empty(), what);
}

/// Every value finite (the library's "no NaN leaks out" rule): the library's own check.
using adapt3r::all_finite;

}  // namespace adapt3r_fuzz
