// SPDX-License-Identifier: MIT
// Safetensors: a validating reader for the safetensors tensor file format.
//
// Layout: an 8-byte little-endian u64 N, N bytes of UTF-8 JSON, then the data buffer. The JSON
// maps tensor names to {"dtype", "shape", "data_offsets": [begin, end)} (offsets relative to the
// buffer) and may hold "__metadata__", a string→string map.
//
// Validation is always on and follows the Rust reference (huggingface/safetensors `tensor.rs`):
// header length ≤ 100 000 000 and inside the file; UTF-8 JSON (leading/trailing JSON whitespace
// accepted, as the Rust reader does; anything else before '{' rejected); known dtypes; element
// and byte counts with checked arithmetic; tensors sorted by offsets must be contiguous, with no
// overlap and no gap, and must cover the buffer exactly (no trailing bytes). Stricter than the
// reference: duplicate keys anywhere in the header are rejected (serde silently keeps one).
//
// Example:
//   auto file = adapt3r::io::Safetensors::open("model.safetensors");
//   if (!file) { report(file.error().what()); return; }
//   const auto* q = file.value().find("encoder.pointcloud_extractor.queries");
//   std::vector<float> w(q->numel);
//   if (auto r = adapt3r::io::read_into<float>(*q, adapt3r::Span<float>(w)); !r) report(...);
//
// Thread-safety: a Safetensors object is immutable after construction; concurrent reads are safe.
// Lifetime: TensorInfo::bytes and zero_copy() pointers point into the file's buffer and live as
// long as the Safetensors object (moving it keeps them valid); parse() borrows the caller's buffer.
#pragma once

#include <algorithm>
#include <cerrno>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <limits>
#include <memory>
#include <string>
#include <string_view>
#include <type_traits>
#include <utility>
#include <vector>

#if defined(__unix__) || defined(__unix) || (defined(__APPLE__) && defined(__MACH__))
#  include <fcntl.h>
#  include <sys/mman.h>
#  include <sys/stat.h>
#  include <unistd.h>
#  define ADAPT3R_HAVE_MMAP 1
#else
#  define ADAPT3R_HAVE_MMAP 0
#endif

#include "adapt3r/core/float16.hpp"
#include "adapt3r/core/index.hpp"
#include "adapt3r/core/result.hpp"
#include "adapt3r/core/span.hpp"
#include "adapt3r/io/dtype.hpp"
#include "adapt3r/io/json.hpp"

namespace adapt3r::io {

/// The Rust reference's limit on the JSON header length (bytes).
inline constexpr std::uint64_t kMaxHeaderSize = 100'000'000;

/// One tensor of a safetensors file, as validated.
struct TensorInfo {
  std::string name;
  DType dtype = DType::F32;
  std::vector<std::uint64_t> shape;  ///< empty for a 0-rank (scalar) tensor
  std::uint64_t numel = 0;           ///< product of shape (1 for a scalar)
  std::uint64_t begin = 0;           ///< data_offsets[0], relative to the data buffer
  std::uint64_t end = 0;             ///< data_offsets[1], one past the last byte
  Span<const std::byte> bytes;       ///< the tensor's little-endian bytes inside the file
};

/// Returns "[4, 256]" for shape {4, 256} and "[]" for a scalar.
[[nodiscard]] inline std::string shape_to_string(Span<const std::uint64_t> shape) {
  std::string s = "[";
  for (std::size_t i = 0; i < shape.size(); ++i) {
    if (i) s += ", ";
    s += std::to_string(shape[i]);
  }
  return s + "]";
}
[[nodiscard]] inline std::string shape_to_string(const std::vector<std::uint64_t>& shape) {
  return shape_to_string(Span<const std::uint64_t>(shape.data(), shape.size()));
}

namespace detail {

[[nodiscard]] inline bool host_is_little_endian() noexcept {
  const std::uint16_t probe = 1;
  unsigned char first;
  std::memcpy(&first, &probe, 1);
  return first == 1;
}

/// Loads a little-endian T from unaligned memory (byte-swapping on big-endian hosts).
template <class T>
[[nodiscard]] inline T load_le(const std::byte* p) noexcept {
  unsigned char b[sizeof(T)];
  std::memcpy(b, p, sizeof(T));
  if (!host_is_little_endian()) std::reverse(b, b + sizeof(T));
  T v;
  std::memcpy(&v, b, sizeof(T));
  return v;
}

/// Owns a file's bytes: memory-mapped read-only where the OS allows, read into memory otherwise.
class FileBuffer {
 public:
  FileBuffer() = default;
  FileBuffer(const FileBuffer&) = delete;
  FileBuffer& operator=(const FileBuffer&) = delete;
  FileBuffer(FileBuffer&& o) noexcept { *this = std::move(o); }
  FileBuffer& operator=(FileBuffer&& o) noexcept {
    if (this != &o) {
      release();
      map_ = std::exchange(o.map_, nullptr);
      map_size_ = std::exchange(o.map_size_, 0);
      heap_ = std::move(o.heap_);
    }
    return *this;
  }
  ~FileBuffer() { release(); }

  static Result<FileBuffer> open(const std::string& path) {
    FileBuffer fb;
#if ADAPT3R_HAVE_MMAP
    const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd < 0)
      return make_error(ErrorCode::io_error, "cannot open '" + path + "': " + std::strerror(errno));
    struct stat st {};
    if (::fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
      ::close(fd);
      return make_error(ErrorCode::io_error, "'" + path + "' is not a regular file");
    }
    if (st.st_size > 0) {
      void* p = ::mmap(nullptr, to_size(st.st_size), PROT_READ, MAP_PRIVATE, fd, 0);
      if (p != MAP_FAILED) {
        fb.map_ = p;
        fb.map_size_ = to_size(st.st_size);
        ::close(fd);
        return fb;
      }
    }
    ::close(fd);
#endif
    // Fallback (no mmap, or mmap refused): read the whole file.
    std::FILE* f = std::fopen(path.c_str(), "rb");
    if (!f) return make_error(ErrorCode::io_error, "cannot open '" + path + "'");
    char chunk[1 << 16];
    std::size_t n;
    while ((n = std::fread(chunk, 1, sizeof chunk, f)) > 0) {
      const auto* b = reinterpret_cast<const std::byte*>(chunk);
      fb.heap_.insert(fb.heap_.end(), b, b + n);
    }
    const bool failed = std::ferror(f) != 0;
    std::fclose(f);
    if (failed) return make_error(ErrorCode::io_error, "error while reading '" + path + "'");
    return fb;
  }
  static FileBuffer copy_of(Span<const std::byte> bytes) {
    FileBuffer fb;
    fb.heap_.assign(bytes.begin(), bytes.end());
    return fb;
  }

  [[nodiscard]] Span<const std::byte> bytes() const noexcept {
    if (map_) return {static_cast<const std::byte*>(map_), map_size_};
    return {heap_.data(), heap_.size()};
  }
  [[nodiscard]] bool mapped() const noexcept { return map_ != nullptr; }

 private:
  void release() noexcept {
#if ADAPT3R_HAVE_MMAP
    if (map_) ::munmap(map_, map_size_);
#endif
    map_ = nullptr;
    map_size_ = 0;
  }
  void* map_ = nullptr;
  std::size_t map_size_ = 0;
  std::vector<std::byte> heap_;
};

[[nodiscard]] inline bool checked_mul(std::uint64_t a, std::uint64_t b,
                                      std::uint64_t& out) noexcept {
  if (a != 0 && b > std::numeric_limits<std::uint64_t>::max() / a) return false;
  out = a * b;
  return true;
}

}  // namespace detail

/// A validated safetensors file or buffer. Move-only; see the file comment for lifetime rules.
class Safetensors {
 public:
  /// Opens and validates `path` (memory-mapped where possible).
  [[nodiscard]] static Result<Safetensors> open(const std::string& path) {
    ADAPT3R_TRY(auto buf, detail::FileBuffer::open(path));
    Safetensors st;
    st.storage_ = std::make_unique<detail::FileBuffer>(std::move(buf));
    if (auto r = st.validate(st.storage_->bytes()); !r) {
      Error e = r.error();
      e.message = "'" + path + "': " + e.message;
      return e;
    }
    return st;
  }
  /// Validates a caller-owned buffer without copying it; the buffer must outlive the result.
  [[nodiscard]] static Result<Safetensors> parse(Span<const std::byte> buffer) {
    Safetensors st;
    ADAPT3R_RETURN_IF_ERROR(st.validate(buffer));
    return st;
  }
  /// Copies `buffer` and validates the copy.
  [[nodiscard]] static Result<Safetensors> parse_copy(Span<const std::byte> buffer) {
    Safetensors st;
    st.storage_ = std::make_unique<detail::FileBuffer>(detail::FileBuffer::copy_of(buffer));
    ADAPT3R_RETURN_IF_ERROR(st.validate(st.storage_->bytes()));
    return st;
  }

  /// All tensors, ordered by their offsets in the file.
  [[nodiscard]] const std::vector<TensorInfo>& tensors() const noexcept { return tensors_; }
  /// Returns the tensor named `name`, or nullptr. O(log n).
  [[nodiscard]] const TensorInfo* find(std::string_view name) const noexcept {
    auto it =
        std::lower_bound(by_name_.begin(), by_name_.end(), name,
                         [&](std::size_t i, std::string_view n) { return tensors_[i].name < n; });
    if (it == by_name_.end() || tensors_[*it].name != name) return nullptr;
    return &tensors_[*it];
  }
  /// Returns the tensor named `name` or a tensor_not_found error naming it.
  [[nodiscard]] Result<const TensorInfo*> get(std::string_view name) const {
    if (const TensorInfo* t = find(name)) return t;
    return make_error(ErrorCode::tensor_not_found, "tensor '" + std::string(name) + "' not found");
  }
  /// The `__metadata__` entries in header order.
  [[nodiscard]] const std::vector<std::pair<std::string, std::string>>& metadata() const noexcept {
    return metadata_;
  }
  /// Returns the metadata value for `key`, or nullptr.
  [[nodiscard]] const std::string* metadata_value(std::string_view key) const noexcept {
    for (const auto& kv : metadata_)
      if (kv.first == key) return &kv.second;
    return nullptr;
  }
  /// True when the bytes are memory-mapped from a file.
  [[nodiscard]] bool memory_mapped() const noexcept { return storage_ && storage_->mapped(); }
  /// Length of the JSON header in bytes.
  [[nodiscard]] std::uint64_t header_size() const noexcept { return header_size_; }

 private:
  Safetensors() = default;

  VoidResult validate(Span<const std::byte> buf) {
    if (buf.size() < 8)
      return make_error(ErrorCode::header_too_small,
                        "file of " + std::to_string(buf.size()) +
                            " bytes is shorter than the 8-byte header length");
    const auto n = detail::load_le<std::uint64_t>(buf.data());
    if (n > kMaxHeaderSize)
      return make_error(ErrorCode::header_too_large, "header length " + std::to_string(n) +
                                                         " exceeds the limit of " +
                                                         std::to_string(kMaxHeaderSize));
    if (n < 2)
      return make_error(ErrorCode::header_too_small,
                        "header length " + std::to_string(n) + " is below 2");
    if (n > buf.size() - 8)
      return make_error(ErrorCode::invalid_header_length,
                        "header length " + std::to_string(n) + " runs past the end of the " +
                            std::to_string(buf.size()) + "-byte file");
    header_size_ = n;
    const std::string_view header(reinterpret_cast<const char*>(buf.data() + 8), to_size(n));
    if (!is_valid_utf8(header))
      return make_error(ErrorCode::invalid_header, "header is not valid UTF-8");
    const std::size_t first = header.find_first_not_of(" \t\r\n");
    if (first == std::string_view::npos || header[first] != '{')
      return make_error(ErrorCode::invalid_header_start, "header does not start with '{'");
    ADAPT3R_TRY(auto parsed, parse_json(header));
    const JsonValue& root = parsed;

    const std::size_t count = root.size();
    tensors_.reserve(count);
    for (std::size_t i = 0; i < count; ++i) {
      const std::string& name = root.keys()[i];
      const JsonValue& v = root.values()[i];
      if (name == "__metadata__") {
        if (v.is_null()) continue;
        if (!v.is_object())
          return make_error(ErrorCode::invalid_header, "__metadata__ is not an object");
        for (std::size_t k = 0; k < v.size(); ++k) {
          if (!v.values()[k].is_string())
            return make_error(ErrorCode::invalid_header,
                              "__metadata__ value for '" + v.keys()[k] + "' is not a string");
          metadata_.emplace_back(v.keys()[k], v.values()[k].as_string());
        }
        continue;
      }
      ADAPT3R_TRY(auto info, parse_entry(name, v));
      tensors_.push_back(std::move(info));
    }

    // Sort by offsets, then require each tensor to start where the previous one ended.
    std::sort(tensors_.begin(), tensors_.end(), [](const TensorInfo& a, const TensorInfo& b) {
      return a.begin != b.begin ? a.begin < b.begin : a.end < b.end;
    });
    std::uint64_t expected_begin = 0;
    for (const TensorInfo& t : tensors_) {
      if (t.begin != expected_begin || t.end < t.begin)
        return make_error(ErrorCode::invalid_offset,
                          "tensor '" + t.name + "': data_offsets [" + std::to_string(t.begin) +
                              ", " + std::to_string(t.end) + "] " +
                              (t.end < t.begin ? "end before begin"
                               : t.begin < expected_begin
                                   ? "overlap the previous tensor, which ends at " +
                                         std::to_string(expected_begin)
                                   : "leave a gap after offset " + std::to_string(expected_begin)));
      std::uint64_t bits = 0;
      if (!detail::checked_mul(t.numel, dtype_bits(t.dtype), bits))
        return make_error(ErrorCode::validation_overflow,
                          "tensor '" + t.name + "': bit count overflows");
      if (bits % 8 != 0)
        return make_error(ErrorCode::misaligned_slice,
                          "tensor '" + t.name + "': " + std::to_string(t.numel) + " elements of " +
                              std::string(dtype_name(t.dtype)) +
                              " are not a whole number of bytes");
      if (t.end - t.begin != bits / 8)
        return make_error(ErrorCode::tensor_invalid_info,
                          "tensor '" + t.name + "': shape " + shape_to_string(t.shape) + " of " +
                              std::string(dtype_name(t.dtype)) + " needs " +
                              std::to_string(bits / 8) + " bytes, data_offsets span " +
                              std::to_string(t.end - t.begin));
      expected_begin = t.end;
    }
    const std::uint64_t data_size = buf.size() - 8 - n;
    if (expected_begin != data_size)
      return make_error(
          ErrorCode::metadata_incomplete_buffer,
          "tensors cover " + std::to_string(expected_begin) + " bytes but the data buffer has " +
              std::to_string(data_size) +
              (expected_begin < data_size ? " (trailing bytes)" : " (file truncated)"));

    const std::byte* data = buf.data() + 8 + n;
    for (TensorInfo& t : tensors_)
      t.bytes = Span<const std::byte>(data + t.begin, to_size(t.end - t.begin));
    by_name_.resize(tensors_.size());
    for (std::size_t i = 0; i < by_name_.size(); ++i) by_name_[i] = i;
    std::sort(by_name_.begin(), by_name_.end(),
              [&](std::size_t a, std::size_t b) { return tensors_[a].name < tensors_[b].name; });
    return Ok{};
  }

  static Result<TensorInfo> parse_entry(const std::string& name, const JsonValue& v) {
    auto bad = [&](const std::string& what) {
      return make_error(ErrorCode::invalid_header, "tensor '" + name + "': " + what);
    };
    if (!v.is_object()) return bad("entry is not an object");
    const JsonValue* dtype = v.find("dtype");
    const JsonValue* shape = v.find("shape");
    const JsonValue* offsets = v.find("data_offsets");
    if (!dtype || !dtype->is_string()) return bad("missing or non-string \"dtype\"");
    if (!shape || !shape->is_array()) return bad("missing or non-array \"shape\"");
    if (!offsets || !offsets->is_array() || offsets->size() != 2)
      return bad("\"data_offsets\" is not an array of two offsets");
    TensorInfo t;
    t.name = name;
    if (!parse_dtype(dtype->as_string(), t.dtype))
      return make_error(ErrorCode::unknown_dtype,
                        "tensor '" + name + "': unknown dtype '" + dtype->as_string() + "'");
    t.numel = 1;
    for (const JsonValue& d : shape->items()) {
      if (!d.is_uint()) return bad("shape entries must be non-negative integers");
      if (!detail::checked_mul(t.numel, d.as_uint(), t.numel))
        return make_error(ErrorCode::validation_overflow,
                          "tensor '" + name + "': element count overflows");
      t.shape.push_back(d.as_uint());
    }
    const JsonValue& b = offsets->items()[0];
    const JsonValue& e = offsets->items()[1];
    if (!b.is_uint() || !e.is_uint()) return bad("data_offsets must be non-negative integers");
    t.begin = b.as_uint();
    t.end = e.as_uint();
    return t;
  }

  std::unique_ptr<detail::FileBuffer> storage_;
  std::vector<TensorInfo> tensors_;
  std::vector<std::size_t> by_name_;
  std::vector<std::pair<std::string, std::string>> metadata_;
  std::uint64_t header_size_ = 0;
};

/// Returns an error naming the tensor unless its shape is `expected`.
[[nodiscard]] inline VoidResult check_shape(const TensorInfo& t,
                                            std::vector<std::uint64_t> expected) {
  if (t.shape == expected) return Ok{};
  return make_error(ErrorCode::shape_mismatch, "tensor '" + t.name + "': expected shape " +
                                                   shape_to_string(expected) + ", got " +
                                                   shape_to_string(t.shape));
}

/// Returns a pointer to the tensor's elements as T without copying, or nullptr when that is not
/// possible (dtype is not exactly T's, the host is big-endian, or the data is misaligned for T).
template <class T>
[[nodiscard]] const T* zero_copy(const TensorInfo& t) noexcept {
  static_assert(std::is_arithmetic_v<T>, "adapt3r::io::zero_copy: T must be an arithmetic type");
  if (t.dtype != dtype_of_v<T>) return nullptr;
  if (sizeof(T) > 1 && !detail::host_is_little_endian()) return nullptr;
  if (reinterpret_cast<std::uintptr_t>(t.bytes.data()) % alignof(T) != 0) return nullptr;
  return reinterpret_cast<const T*>(t.bytes.data());
}

namespace detail {
template <class T, class Src>
[[nodiscard]] bool int_fits(Src v) noexcept {
  if constexpr (std::is_same_v<T, bool>) {
    return v == 0 || v == 1;
  } else if constexpr (std::is_signed_v<Src> && std::is_signed_v<T>) {
    return v >= std::numeric_limits<T>::min() && v <= std::numeric_limits<T>::max();
  } else if constexpr (std::is_signed_v<Src>) {
    return v >= 0 && static_cast<std::make_unsigned_t<Src>>(v) <= std::numeric_limits<T>::max();
  } else {
    return v <= static_cast<std::make_unsigned_t<T>>(std::numeric_limits<T>::max());
  }
}
template <class T, class Src>
[[nodiscard]] bool convert_ints(const TensorInfo& t, T* out) noexcept {
  const std::byte* p = t.bytes.data();
  for (std::uint64_t i = 0; i < t.numel; ++i, p += sizeof(Src)) {
    const Src v = load_le<Src>(p);
    if (!int_fits<T>(v)) return false;
    out[i] = static_cast<T>(v);
  }
  return true;
}
}  // namespace detail

/// Copies the tensor's elements into `out`, converting: F16/BF16/F32/F64 into float or double
/// (F64 into float rounds to nearest); BOOL and integer dtypes into any integer type or bool when
/// every value fits. @returns shape_mismatch if out.size() != numel, dtype_mismatch otherwise.
template <class T>
[[nodiscard]] VoidResult read_into(const TensorInfo& t, Span<T> out) {
  static_assert(std::is_arithmetic_v<T>, "adapt3r::io::read_into: T must be an arithmetic type");
  if (out.size() != t.numel)
    return make_error(ErrorCode::shape_mismatch,
                      "tensor '" + t.name + "': has " + std::to_string(t.numel) +
                          " elements (shape " + shape_to_string(t.shape) + "), the destination " +
                          std::to_string(out.size()));
  T* dst = out.data();
  const std::byte* p = t.bytes.data();
  const std::size_t n = to_size(t.numel);
  if constexpr (std::is_floating_point_v<T>) {
    switch (t.dtype) {
      case DType::F32:
        if constexpr (std::is_same_v<T, float>) {
          if (detail::host_is_little_endian()) {
            if (n) std::memcpy(dst, p, n * sizeof(float));
            return Ok{};
          }
        }
        for (std::size_t i = 0; i < n; ++i)
          dst[i] = static_cast<T>(detail::load_le<float>(p + 4 * i));
        return Ok{};
      case DType::F64:
        for (std::size_t i = 0; i < n; ++i)
          dst[i] = static_cast<T>(detail::load_le<double>(p + 8 * i));
        return Ok{};
      case DType::F16:
        for (std::size_t i = 0; i < n; ++i)
          dst[i] = static_cast<T>(half_bits_to_float(detail::load_le<std::uint16_t>(p + 2 * i)));
        return Ok{};
      case DType::BF16:
        for (std::size_t i = 0; i < n; ++i)
          dst[i] =
              static_cast<T>(bfloat16_bits_to_float(detail::load_le<std::uint16_t>(p + 2 * i)));
        return Ok{};
      default:
        break;
    }
  } else {
    bool fits = true;
    switch (t.dtype) {
      case DType::BOOL: {
        for (std::size_t i = 0; i < n && fits; ++i) {
          const auto b = std::to_integer<unsigned>(p[i]);
          fits = b <= 1;
          dst[i] = static_cast<T>(b);
        }
        if (!fits)
          return make_error(ErrorCode::dtype_mismatch,
                            "tensor '" + t.name + "': BOOL byte other than 0 or 1");
        return Ok{};
      }
      case DType::U8:
        fits = detail::convert_ints<T, std::uint8_t>(t, dst);
        break;
      case DType::I8:
        fits = detail::convert_ints<T, std::int8_t>(t, dst);
        break;
      case DType::U16:
        fits = detail::convert_ints<T, std::uint16_t>(t, dst);
        break;
      case DType::I16:
        fits = detail::convert_ints<T, std::int16_t>(t, dst);
        break;
      case DType::U32:
        fits = detail::convert_ints<T, std::uint32_t>(t, dst);
        break;
      case DType::I32:
        fits = detail::convert_ints<T, std::int32_t>(t, dst);
        break;
      case DType::U64:
        fits = detail::convert_ints<T, std::uint64_t>(t, dst);
        break;
      case DType::I64:
        fits = detail::convert_ints<T, std::int64_t>(t, dst);
        break;
      default:
        return make_error(ErrorCode::dtype_mismatch, "tensor '" + t.name + "': dtype " +
                                                         std::string(dtype_name(t.dtype)) +
                                                         " cannot be read as an integer type");
    }
    if (!fits)
      return make_error(ErrorCode::dtype_mismatch,
                        "tensor '" + t.name + "': a value of dtype " +
                            std::string(dtype_name(t.dtype)) +
                            " does not fit the destination integer type");
    return Ok{};
  }
  return make_error(ErrorCode::dtype_mismatch, "tensor '" + t.name + "': dtype " +
                                                   std::string(dtype_name(t.dtype)) +
                                                   " cannot be converted to a floating-point type");
}

/// Returns the tensor's elements converted to T (see read_into for the rules).
template <class T>
[[nodiscard]] Result<std::vector<T>> read_vector(const TensorInfo& t) {
  static_assert(
      !std::is_same_v<T, bool>,
      "adapt3r::io::read_vector: std::vector<bool> has no storage to read into; read BOOL "
      "tensors as std::uint8_t (values 0 and 1)");
  if (t.numel > std::numeric_limits<std::size_t>::max() / sizeof(T))
    return make_error(ErrorCode::validation_overflow,
                      "tensor '" + t.name + "' is too large for this host");
  std::vector<T> v(to_size(t.numel));
  ADAPT3R_RETURN_IF_ERROR(read_into<T>(t, Span<T>(v.data(), v.size())));
  return v;
}

}  // namespace adapt3r::io
