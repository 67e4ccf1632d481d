// SPDX-License-Identifier: MIT
// The one place for preprocessor configuration: assertions, exception detection, FP contraction guards.
#pragma once

#include <cstdio>
#include <cstdlib>

// ---------------------------------------------------------------------------------------------
// Exceptions. The library compiles with -fno-exceptions: every fallible cold path returns a
// Result (core/result.hpp); the throwing convenience wrappers exist only when exceptions do.
#ifndef ADAPT3R_HAS_EXCEPTIONS
#  if defined(__cpp_exceptions) || defined(__EXCEPTIONS) || defined(_CPPUNWIND)
#    define ADAPT3R_HAS_EXCEPTIONS 1
#  else
#    define ADAPT3R_HAS_EXCEPTIONS 0
#  endif
#endif

// ---------------------------------------------------------------------------------------------
// Assertions guard preconditions on hot paths (sizes, non-null buffers). They are on unless NDEBUG
// (or ADAPT3R_ENABLE_ASSERTS=0) and call a handler that users may replace at run time with
// adapt3r::set_assert_handler, or at compile time by defining ADAPT3R_ASSERT themselves.
// Data problems are never asserted: they are reported as a Status.
#ifndef ADAPT3R_ENABLE_ASSERTS
#  ifdef NDEBUG
#    define ADAPT3R_ENABLE_ASSERTS 0
#  else
#    define ADAPT3R_ENABLE_ASSERTS 1
#  endif
#endif

namespace adapt3r {

/// Signature of an assertion handler; it must not return (abort, longjmp or throw).
using AssertHandler = void (*)(const char* condition, const char* message, const char* file,
                               int line);

namespace detail {
[[noreturn]] inline void default_assert_handler(const char* condition, const char* message,
                                                const char* file, int line) noexcept {
  std::fprintf(stderr, "%s:%d: adapt3r assertion `%s` failed: %s\n", file, line, condition,
               message);
  std::abort();
}
inline AssertHandler& assert_handler_slot() noexcept {
  static AssertHandler handler = nullptr;
  return handler;
}
[[noreturn]] inline void assert_fail(const char* condition, const char* message, const char* file,
                                     int line) noexcept {
  if (AssertHandler h = assert_handler_slot()) h(condition, message, file, line);
  default_assert_handler(condition, message, file, line);
}
}  // namespace detail

/// Installs `handler` for failed ADAPT3R_ASSERTs (nullptr restores the default, which prints one
/// line to stderr and aborts). Returns the previous handler. Not thread-safe against a
/// concurrent failing assertion; set it once at start-up.
inline AssertHandler set_assert_handler(AssertHandler handler) noexcept {
  AssertHandler previous = detail::assert_handler_slot();
  detail::assert_handler_slot() = handler;
  return previous;
}

}  // namespace adapt3r

#ifndef ADAPT3R_ASSERT
#  if ADAPT3R_ENABLE_ASSERTS
#    define ADAPT3R_ASSERT(cond, msg)                                                \
      do {                                                                           \
        if (!(cond)) ::adapt3r::detail::assert_fail(#cond, msg, __FILE__, __LINE__); \
      } while (false)
#  else
#    define ADAPT3R_ASSERT(cond, msg) \
      do {                            \
        (void)sizeof(cond);           \
      } while (false)
#  endif
#endif

// ---------------------------------------------------------------------------------------------
// Floating-point contraction. Where the reference's float32 evaluation order must be reproduced
// bit for bit (fp16 deprojection, the pinned hand-frame transform, FPS distances), a fused
// multiply-add would change the result. GCC contracts a*b+c by default in GNU mode and ignores
// the STDC pragma, so such functions carry ADAPT3R_NO_FP_CONTRACT (a function attribute for GCC,
// which also holds under -ffp-contract=fast) and open their body with ADAPT3R_FP_CONTRACT_OFF_SCOPE
// (a pragma for clang and MSVC). Clang honours the pragma under its default (-ffp-contract=on) and
// under -ffp-contract=fast-honor-pragmas, but not under -ffp-contract=fast: don't build with that.
// GCC's attribute keeps such a function from being inlined into callers with other options, so it
// goes on whole loops, not on per-element helpers.
#if defined(__clang__)
#  define ADAPT3R_NO_FP_CONTRACT
#  define ADAPT3R_FP_CONTRACT_OFF_SCOPE _Pragma("clang fp contract(off)")
#elif defined(__GNUC__)
#  define ADAPT3R_NO_FP_CONTRACT __attribute__((optimize("fp-contract=off")))
#  define ADAPT3R_FP_CONTRACT_OFF_SCOPE
#elif defined(_MSC_VER)
#  define ADAPT3R_NO_FP_CONTRACT
#  define ADAPT3R_FP_CONTRACT_OFF_SCOPE __pragma(fp_contract(off))
#else
#  define ADAPT3R_NO_FP_CONTRACT
#  define ADAPT3R_FP_CONTRACT_OFF_SCOPE
#endif

// ---------------------------------------------------------------------------------------------
// Small portability helpers.
#if defined(__GNUC__) || defined(__clang__)
#  define ADAPT3R_RESTRICT __restrict__
#  define ADAPT3R_LIKELY(x) __builtin_expect(!!(x), 1)
#  define ADAPT3R_UNLIKELY(x) __builtin_expect(!!(x), 0)
#  define ADAPT3R_NOINLINE __attribute__((noinline))
#elif defined(_MSC_VER)
#  define ADAPT3R_RESTRICT __restrict
#  define ADAPT3R_LIKELY(x) (x)
#  define ADAPT3R_UNLIKELY(x) (x)
#  define ADAPT3R_NOINLINE __declspec(noinline)
#else
#  define ADAPT3R_RESTRICT
#  define ADAPT3R_LIKELY(x) (x)
#  define ADAPT3R_UNLIKELY(x) (x)
#  define ADAPT3R_NOINLINE
#endif
