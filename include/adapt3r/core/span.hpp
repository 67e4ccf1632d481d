// SPDX-License-Identifier: MIT
// Span<T>: a non-owning view of contiguous elements (std::span is C++20; we target C++17).
#pragma once

#include <cstddef>
#include <type_traits>

#include "adapt3r/config.hpp"

namespace adapt3r {

/// A pointer and a length. Never owns; the viewed memory must outlive the span.
template <class T>
class Span {
 public:
  using element_type = T;
  using value_type = std::remove_cv_t<T>;

  constexpr Span() noexcept = default;
  constexpr Span(T* data, std::size_t size) noexcept : data_(data), size_(size) {}
  /// A span over any contiguous container with data() and size() (std::vector, std::array, ...).
  template <class Container,
            class = std::enable_if_t<std::is_convertible_v<
                std::remove_pointer_t<decltype(std::declval<Container&>().data())> (*)[], T (*)[]>>>
  constexpr Span(Container& c) noexcept : data_(c.data()), size_(c.size()) {}  // NOLINT
  /// Span<const T> from Span<T>.
  template <class U, class = std::enable_if_t<std::is_convertible_v<U (*)[], T (*)[]>>>
  constexpr Span(Span<U> other) noexcept : data_(other.data()), size_(other.size()) {}  // NOLINT

  [[nodiscard]] constexpr T* data() const noexcept { return data_; }
  [[nodiscard]] constexpr std::size_t size() const noexcept { return size_; }
  [[nodiscard]] constexpr std::size_t size_bytes() const noexcept { return size_ * sizeof(T); }
  [[nodiscard]] constexpr bool empty() const noexcept { return size_ == 0; }
  [[nodiscard]] constexpr T* begin() const noexcept { return data_; }
  [[nodiscard]] constexpr T* end() const noexcept { return data_ + size_; }
  /// @pre i < size()
  constexpr T& operator[](std::size_t i) const noexcept {
    ADAPT3R_ASSERT(i < size_, "Span::operator[]: index out of range");
    return data_[i];
  }
  /// Returns the `count` elements starting at `offset`. @pre offset + count <= size()
  [[nodiscard]] constexpr Span subspan(std::size_t offset, std::size_t count) const noexcept {
    ADAPT3R_ASSERT(offset <= size_ && count <= size_ - offset, "Span::subspan: out of range");
    return Span(data_ + offset, count);
  }

 private:
  T* data_ = nullptr;
  std::size_t size_ = 0;
};

}  // namespace adapt3r
