// SPDX-License-Identifier: MIT
// Workspace (one aligned allocation made at construction) and Arena (a bump allocator over it).
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstring>
#include <memory>
#include <new>
#include <string>

#include "adapt3r/config.hpp"
#include "adapt3r/core/result.hpp"
#include "adapt3r/core/span.hpp"

namespace adapt3r {

/// Alignment of every Arena allocation: a cache line, which also covers every SIMD width in use.
inline constexpr std::size_t workspace_alignment = 64;

/// Returns `n` rounded up to a multiple of workspace_alignment.
[[nodiscard]] constexpr std::size_t align_workspace(std::size_t n) noexcept {
  return (n + workspace_alignment - 1) / workspace_alignment * workspace_alignment;
}

/// Sums the sizes of Arena allocations with the Arena's own alignment rule, so a layer can say at
/// construction how many bytes its forward pass will take.
class WorkspaceSize {
 public:
  /// Adds room for `count` elements of T (one Arena::allocate<T>(count) call).
  template <class T>
  WorkspaceSize& add(std::size_t count) noexcept {
    bytes_ = align_workspace(bytes_) + count * sizeof(T);
    return *this;
  }
  /// Adds another request (allocations made one after the other).
  WorkspaceSize& add(const WorkspaceSize& other) noexcept {
    bytes_ = align_workspace(bytes_) + align_workspace(other.bytes_);
    return *this;
  }
  /// Keeps the larger of the two (allocations that reuse the same memory, one after the other).
  WorkspaceSize& max(const WorkspaceSize& other) noexcept {
    if (other.bytes_ > bytes_) bytes_ = other.bytes_;
    return *this;
  }
  [[nodiscard]] std::size_t bytes() const noexcept { return align_workspace(bytes_); }

 private:
  std::size_t bytes_ = 0;
};

/// One 64-byte-aligned buffer, allocated once (cold path) and reused by every forward pass.
class Workspace {
 public:
  Workspace() = default;

  /// Allocates `bytes` (rounded up to the alignment), zero-filled. Fails with invalid_argument
  /// if the system has no memory for it; never throws.
  [[nodiscard]] static Result<Workspace> create(std::size_t bytes) {
    Workspace w;
    const std::size_t n = align_workspace(bytes);
    if (n == 0) return w;
    w.data_.reset(new (std::align_val_t(workspace_alignment), std::nothrow) std::byte[n]);
    if (!w.data_) {
      return make_error(ErrorCode::invalid_argument,
                        "Workspace::create: cannot allocate " + std::to_string(n) + " bytes");
    }
    // Touch every page now: a first touch in the hot path is a page fault (latency), and the
    // resident set would keep growing as rarer paths reach new parts of the buffer.
    std::memset(w.data_.get(), 0, n);
    w.size_ = n;
    return w;
  }

  [[nodiscard]] std::byte* data() noexcept { return data_.get(); }
  [[nodiscard]] const std::byte* data() const noexcept { return data_.get(); }
  [[nodiscard]] std::size_t size_bytes() const noexcept { return size_; }
  [[nodiscard]] Span<std::byte> bytes() noexcept { return {data_.get(), size_}; }

 private:
  struct AlignedDelete {
    void operator()(std::byte* p) const noexcept {
      ::operator delete[](p, std::align_val_t(workspace_alignment));
    }
  };
  std::unique_ptr<std::byte[], AlignedDelete> data_;
  std::size_t size_ = 0;
};

/// A bump allocator over caller memory: allocate() hands out aligned slices, reset()/rewind()
/// give them back. Never owns and never allocates; running out of room is a programming error
/// (the sizes come from WorkspaceSize at construction) and is asserted.
class Arena {
 public:
  Arena() = default;
  /// @pre `memory` is workspace_alignment-aligned (Workspace::bytes() is).
  explicit Arena(Span<std::byte> memory) noexcept : base_(memory.data()), capacity_(memory.size()) {
    ADAPT3R_ASSERT(reinterpret_cast<std::uintptr_t>(base_) % workspace_alignment == 0,
                   "Arena: memory must be 64-byte aligned");
  }

  /// Returns room for `count` T, 64-byte aligned. Contents are unspecified (not zeroed).
  /// @pre the arena has room (see WorkspaceSize).
  template <class T>
  [[nodiscard]] Span<T> allocate(std::size_t count) noexcept {
    const std::size_t start = align_workspace(used_);
    const std::size_t need = count * sizeof(T);
    ADAPT3R_ASSERT(start <= capacity_ && need <= capacity_ - start,
                   "Arena::allocate: workspace too small for this call");
    used_ = start + need;
    if (used_ > peak_) peak_ = used_;
    return {reinterpret_cast<T*>(base_ + start), count};
  }

  /// Returns a position that rewind() can go back to (frees everything allocated after it).
  [[nodiscard]] std::size_t mark() const noexcept { return used_; }
  void rewind(std::size_t position) noexcept {
    ADAPT3R_ASSERT(position <= used_, "Arena::rewind: position after the current one");
    used_ = position;
  }
  void reset() noexcept { used_ = 0; }

  [[nodiscard]] std::size_t used_bytes() const noexcept { return used_; }
  /// Returns the most ever in use at once: what a WorkspaceSize estimate can be checked against.
  [[nodiscard]] std::size_t peak_bytes() const noexcept { return peak_; }
  [[nodiscard]] std::size_t capacity_bytes() const noexcept { return capacity_; }

 private:
  std::byte* base_ = nullptr;
  std::size_t capacity_ = 0;
  std::size_t used_ = 0;
  std::size_t peak_ = 0;
};

}  // namespace adapt3r
