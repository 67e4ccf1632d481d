// SPDX-License-Identifier: MIT
// Test support: replaces the global operator new/delete to count heap allocations.
//
// Include this header in exactly ONE translation unit of a test executable (the replacement is
// program-wide). Then:   const long before = adapt3r::test::allocation_count();
//                        hot_path();
//                        CHECK(adapt3r::test::allocation_count() == before);
// It also sees allocations Eigen's EIGEN_RUNTIME_NO_MALLOC check cannot (std containers, our own).
#pragma once

#include <Eigen/Core>
#include <atomic>
#include <cstddef>
#include <cstdlib>
#include <new>

namespace adapt3r::test {
inline std::atomic<long>& allocation_counter() noexcept {
  static std::atomic<long> n{0};
  return n;
}
/// Number of operator new calls since the program started.
inline long allocation_count() noexcept {
  return allocation_counter().load(std::memory_order_relaxed);
}
inline std::atomic<std::size_t>& allocated_bytes_counter() noexcept {
  static std::atomic<std::size_t> n{0};
  return n;
}
/// Bytes requested by operator new calls since the program started.
inline std::size_t allocated_bytes() noexcept {
  return allocated_bytes_counter().load(std::memory_order_relaxed);
}
inline std::atomic<long>& refused_counter() noexcept {
  static std::atomic<long> n{0};
  return n;
}
/// Makes the next `n` operator new calls fail as an exhausted system would (nullptr from the
/// nothrow forms, std::bad_alloc from the others).
inline void refuse_next_allocations(long n) noexcept {
  refused_counter().store(n, std::memory_order_relaxed);
}

/// Returns the heap allocations f() makes, counted here, with Eigen's malloc check armed too
/// (tests are built with EIGEN_RUNTIME_NO_MALLOC and without NDEBUG, so an Eigen allocation asserts).
template <class F>
long allocations_during(F&& f) {
  const long before = allocation_count();
  Eigen::internal::set_is_malloc_allowed(false);
  f();
  Eigen::internal::set_is_malloc_allowed(true);
  return allocation_count() - before;
}
}  // namespace adapt3r::test

// Out of line (noinline) so GCC does not pair an inlined malloc/free with new/delete expressions
// it sees and warn about a mismatch.
#if defined(__GNUC__)
#  define ADAPT3R_TEST_NOINLINE __attribute__((noinline))
#else
#  define ADAPT3R_TEST_NOINLINE
#endif

namespace adapt3r::test::detail {
inline void* counted_alloc(std::size_t n, std::size_t align) noexcept {
  allocation_counter().fetch_add(1, std::memory_order_relaxed);
  allocated_bytes_counter().fetch_add(n, std::memory_order_relaxed);
  if (refused_counter().load(std::memory_order_relaxed) > 0 &&
      refused_counter().fetch_sub(1, std::memory_order_relaxed) > 0)
    return nullptr;
  if (align <= alignof(std::max_align_t)) return std::malloc(n ? n : 1);
  return std::aligned_alloc(align, (n + align - 1) / align * align);
}
}  // namespace adapt3r::test::detail

ADAPT3R_TEST_NOINLINE void* operator new(std::size_t n) {
  if (void* p = adapt3r::test::detail::counted_alloc(n, 0)) return p;
  throw std::bad_alloc();
}
ADAPT3R_TEST_NOINLINE void* operator new[](std::size_t n) {
  if (void* p = adapt3r::test::detail::counted_alloc(n, 0)) return p;
  throw std::bad_alloc();
}
ADAPT3R_TEST_NOINLINE void* operator new(std::size_t n, std::align_val_t a) {
  if (void* p = adapt3r::test::detail::counted_alloc(n, static_cast<std::size_t>(a))) return p;
  throw std::bad_alloc();
}
ADAPT3R_TEST_NOINLINE void* operator new[](std::size_t n, std::align_val_t a) {
  if (void* p = adapt3r::test::detail::counted_alloc(n, static_cast<std::size_t>(a))) return p;
  throw std::bad_alloc();
}
ADAPT3R_TEST_NOINLINE void* operator new(std::size_t n, const std::nothrow_t&) noexcept {
  return adapt3r::test::detail::counted_alloc(n, 0);
}
ADAPT3R_TEST_NOINLINE void* operator new[](std::size_t n, const std::nothrow_t&) noexcept {
  return adapt3r::test::detail::counted_alloc(n, 0);
}
ADAPT3R_TEST_NOINLINE void* operator new(std::size_t n, std::align_val_t a,
                                         const std::nothrow_t&) noexcept {
  return adapt3r::test::detail::counted_alloc(n, static_cast<std::size_t>(a));
}
ADAPT3R_TEST_NOINLINE void* operator new[](std::size_t n, std::align_val_t a,
                                           const std::nothrow_t&) noexcept {
  return adapt3r::test::detail::counted_alloc(n, static_cast<std::size_t>(a));
}
// GCC 12 pairs the replaced new with the free() below once both are visible and warns
// (-Wmismatched-new-delete); they are a matched pair by construction.
#if defined(__GNUC__) && !defined(__clang__)
#  pragma GCC diagnostic push
#  pragma GCC diagnostic ignored "-Wmismatched-new-delete"
#endif
ADAPT3R_TEST_NOINLINE void operator delete(void* p) noexcept { std::free(p); }
ADAPT3R_TEST_NOINLINE void operator delete[](void* p) noexcept { std::free(p); }
ADAPT3R_TEST_NOINLINE void operator delete(void* p, std::size_t) noexcept { std::free(p); }
ADAPT3R_TEST_NOINLINE void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
ADAPT3R_TEST_NOINLINE void operator delete(void* p, std::align_val_t) noexcept { std::free(p); }
ADAPT3R_TEST_NOINLINE void operator delete[](void* p, std::align_val_t) noexcept { std::free(p); }
ADAPT3R_TEST_NOINLINE void operator delete(void* p, std::size_t, std::align_val_t) noexcept {
  std::free(p);
}
ADAPT3R_TEST_NOINLINE void operator delete[](void* p, std::size_t, std::align_val_t) noexcept {
  std::free(p);
}
#if defined(__GNUC__) && !defined(__clang__)
#  pragma GCC diagnostic pop
#endif
