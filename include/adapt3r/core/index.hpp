// SPDX-License-Identifier: MIT
// to_size: the one conversion from a signed index or a 64-bit count to std::size_t (subscripts
// and container sizes), so the many call sites read as what they do rather than as casts.
#pragma once

#include <cstddef>
#include <type_traits>

namespace adapt3r {

/// static_cast<std::size_t>(i) for an integer i. The caller guarantees i >= 0 and, for a 64-bit
/// count on a 32-bit host, that it fits (the loaders range-check file sizes before converting).
template <class I>
[[nodiscard]] constexpr std::size_t to_size(I i) noexcept {
  static_assert(std::is_integral_v<I>, "adapt3r::to_size: integers only");
  return static_cast<std::size_t>(i);
}

}  // namespace adapt3r
