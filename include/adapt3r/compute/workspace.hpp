// SPDX-License-Identifier: MIT
// The memory model: a size query (WorkspaceSize, BufferLayout measuring), one 64-byte-aligned
// block (Workspace: allocated once, or the caller's own memory) and two ways to cut it: a
// BufferLayout for the buffers that live as long as the workspace, an Arena for per-call scratch.
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstring>
#include <memory>
#include <new>
#include <string>
#include <type_traits>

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

/// One 64-byte-aligned block, made once (cold path) and reused by every call: allocated and owned
/// (create), or the caller's own memory (borrow: a controller with a static pool hands its block
/// in after a size query). Either way it is zero-filled when made.
class Workspace {
 public:
  Workspace() = default;

  /// Allocates `bytes` (rounded up to the alignment), zero-filled. Fails with invalid_argument
  /// if the system has no memory for it; never throws.
  [[nodiscard]] static Result<Workspace> create(std::size_t bytes) {
    Workspace w;
    const std::size_t n = align_workspace(bytes);
    if (n == 0) return w;
    w.owned_.reset(new (std::align_val_t(workspace_alignment), std::nothrow) std::byte[n]);
    if (!w.owned_) {
      return make_error(ErrorCode::invalid_argument,
                        "Workspace::create: cannot allocate " + std::to_string(n) + " bytes");
    }
    w.adopt(w.owned_.get(), n);
    return w;
  }

  /// Uses `block` (not owned: it must outlive the workspace), zero-filled here. Fails with
  /// invalid_argument, naming both sizes, if it holds fewer than `bytes` (rounded up to the
  /// alignment) or is not workspace_alignment-aligned.
  [[nodiscard]] static Result<Workspace> borrow(Span<std::byte> block, std::size_t bytes) {
    Workspace w;
    const std::size_t n = align_workspace(bytes);
    if (reinterpret_cast<std::uintptr_t>(block.data()) % workspace_alignment != 0)
      return make_error(ErrorCode::invalid_argument, "Workspace::borrow: the block must be " +
                                                         std::to_string(workspace_alignment) +
                                                         "-byte aligned");
    if (block.size() < n)
      return make_error(ErrorCode::invalid_argument,
                        "Workspace::borrow: the block holds " + std::to_string(block.size()) +
                            " bytes, the workspace needs " + std::to_string(n));
    if (n > 0) w.adopt(block.data(), n);
    return w;
  }

  [[nodiscard]] std::byte* data() noexcept { return data_; }
  [[nodiscard]] const std::byte* data() const noexcept { return data_; }
  [[nodiscard]] std::size_t size_bytes() const noexcept { return size_; }
  /// The whole block.
  [[nodiscard]] Span<std::byte> memory() noexcept { return {data_, size_}; }
  /// True when the block was allocated by create() (and is freed with the workspace).
  [[nodiscard]] bool owns_memory() const noexcept { return owned_ != nullptr; }

 private:
  void adopt(std::byte* p, std::size_t n) noexcept {
    // Touch every page now: a first touch in the hot path is a page fault (latency), and the
    // resident set would keep growing as rarer paths reach new parts of the block.
    std::memset(p, 0, n);
    data_ = p;
    size_ = n;
  }
  struct AlignedDelete {
    void operator()(std::byte* p) const noexcept {
      ::operator delete[](p, std::align_val_t(workspace_alignment));
    }
  };
  std::unique_ptr<std::byte[], AlignedDelete> owned_;
  std::byte* data_ = nullptr;
  std::size_t size_ = 0;
};

/// Lays the buffers of a workspace out in one block. The same layout code runs twice: measuring
/// (a default-constructed BufferLayout: take() returns spans without memory and only counts) and
/// carving (over the block: take() returns slices of it, in the same order), so the size a
/// workspace reports is by construction the memory its buffers use. Every slice starts on
/// workspace_alignment, as Arena's do.
class BufferLayout {
 public:
  /// Measuring.
  BufferLayout() = default;
  /// Carving `block` (Workspace::memory()).
  explicit BufferLayout(Span<std::byte> block) noexcept
      : base_(block.data()), capacity_(block.size()) {
    ADAPT3R_ASSERT(base_ != nullptr || capacity_ == 0, "BufferLayout: null block");
    ADAPT3R_ASSERT(reinterpret_cast<std::uintptr_t>(base_) % workspace_alignment == 0,
                   "BufferLayout: block must be 64-byte aligned");
    carving_ = true;
  }

  /// Returns room for `count` T: a slice of the block (carving; its bytes are what the block
  /// held, zero in a fresh Workspace, for trivial types; default-constructed elements otherwise),
  /// or {nullptr, count} (measuring).
  /// @pre carving: the block holds the measured size.
  template <class T>
  [[nodiscard]] Span<T> take(std::size_t count) noexcept {
    static_assert(std::is_trivially_destructible_v<T>,
                  "BufferLayout: no destructor ever runs on a buffer's elements");
    static_assert(alignof(T) <= workspace_alignment, "BufferLayout: over-aligned type");
    const std::size_t start = align_workspace(used_);
    used_ = start + count * sizeof(T);
    if (!carving_) return {nullptr, count};
    ADAPT3R_ASSERT(used_ <= capacity_, "BufferLayout::take: block smaller than the measured size");
    T* p = reinterpret_cast<T*>(base_ + start);
    if constexpr (!std::is_trivially_default_constructible_v<T>)
      for (std::size_t i = 0; i < count; ++i) new (p + i) T;
    return {p, count};
  }
  /// Returns the bytes of a per-call scratch request, for an Arena.
  [[nodiscard]] Span<std::byte> take(const WorkspaceSize& scratch) noexcept {
    return take<std::byte>(scratch.bytes());
  }

  /// Bytes laid out so far (rounded up to the alignment): after a measuring pass, the block size.
  [[nodiscard]] std::size_t size_bytes() const noexcept { return align_workspace(used_); }
  /// The same, as a size query's answer.
  [[nodiscard]] WorkspaceSize size() const noexcept {
    return WorkspaceSize().add<std::byte>(used_);
  }

 private:
  std::byte* base_ = nullptr;
  std::size_t capacity_ = 0;
  std::size_t used_ = 0;
  bool carving_ = false;
};

/// A bump allocator over caller memory: allocate() hands out aligned slices, reset()/rewind()
/// give them back. Never owns and never allocates; running out of room is a programming error
/// (the sizes come from WorkspaceSize at construction) and is asserted.
class Arena {
 public:
  Arena() = default;
  /// @pre `memory` is workspace_alignment-aligned (Workspace::memory() and BufferLayout's are).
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
