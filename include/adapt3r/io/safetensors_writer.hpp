// SPDX-License-Identifier: MIT
// SafetensorsWriter: builds safetensors files (model export from C++, test fixtures, results).
//
// Output matches the Rust reference writer: tensors ordered by descending element alignment,
// then by name; header padded with spaces to a multiple of 8 bytes, so every tensor is naturally
// aligned when the file is mapped, and zero_copy() views work on the result.
#pragma once

#include <cstdio>
#include <map>
#include <string>
#include <vector>

#include "adapt3r/core/index.hpp"
#include "adapt3r/io/safetensors.hpp"

namespace adapt3r::io {

/// Writes `bytes` to `path` (created or truncated); io_error naming the file on failure.
[[nodiscard]] inline VoidResult write_bytes(const std::string& path, Span<const std::byte> bytes) {
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (!f) return make_error(ErrorCode::io_error, "cannot create '" + path + "'");
  const bool ok = std::fwrite(bytes.data(), 1, bytes.size(), f) == bytes.size();
  const bool closed = std::fclose(f) == 0;
  if (!ok || !closed) return make_error(ErrorCode::io_error, "error while writing '" + path + "'");
  return Ok{};
}

/// Collects tensors (copied on add) and metadata, then serialises them. Not thread-safe.
class SafetensorsWriter {
 public:
  /// Adds a tensor from raw little-endian bytes. @returns duplicate_key, invalid_argument (bad
  /// name) or tensor_invalid_info (byte count does not match shape × dtype).
  [[nodiscard]] VoidResult add_raw(const std::string& name, DType dtype,
                                   std::vector<std::uint64_t> shape,
                                   Span<const std::byte> little_endian_bytes) {
    if (name == "__metadata__" || !is_valid_utf8(name))
      return make_error(ErrorCode::invalid_argument,
                        "tensor name '" + name + "' is reserved or not UTF-8");
    if (tensors_.count(name))
      return make_error(ErrorCode::duplicate_key, "tensor '" + name + "' added twice");
    std::uint64_t numel = 1, bits = 0;
    for (std::uint64_t d : shape)
      if (!detail::checked_mul(numel, d, numel))
        return make_error(ErrorCode::validation_overflow,
                          "tensor '" + name + "': element count overflows");
    if (!detail::checked_mul(numel, dtype_bits(dtype), bits) || bits % 8 != 0 ||
        bits / 8 != little_endian_bytes.size())
      return make_error(ErrorCode::tensor_invalid_info,
                        "tensor '" + name + "': shape " + shape_to_string(shape) + " of " +
                            std::string(dtype_name(dtype)) + " does not match " +
                            std::to_string(little_endian_bytes.size()) + " bytes");
    Entry& e = tensors_[name];
    e.dtype = dtype;
    e.shape = std::move(shape);
    e.bytes.assign(little_endian_bytes.begin(), little_endian_bytes.end());
    return Ok{};
  }

  /// Adds a tensor of T's own dtype (float → F32, std::int64_t → I64, bool → BOOL, ...).
  template <class T>
  [[nodiscard]] VoidResult add(const std::string& name, std::vector<std::uint64_t> shape,
                               Span<const T> values) {
    static_assert(std::is_arithmetic_v<T>, "SafetensorsWriter::add: T must be an arithmetic type");
    std::vector<std::byte> bytes(values.size() * sizeof(T));
    for (std::size_t i = 0; i < values.size(); ++i)
      store_le(bytes.data() + i * sizeof(T), values[i]);
    return add_raw(name, dtype_of_v<T>, std::move(shape),
                   Span<const std::byte>(bytes.data(), bytes.size()));
  }

  /// Adds float/double values stored as `target` (F16, BF16 and F32 round to nearest even).
  template <class T>
  [[nodiscard]] VoidResult add_as(const std::string& name, DType target,
                                  std::vector<std::uint64_t> shape, Span<const T> values) {
    static_assert(std::is_floating_point_v<T>,
                  "SafetensorsWriter::add_as: T must be float or double");
    std::vector<std::byte> bytes;
    switch (target) {
      case DType::F16:
      case DType::BF16:
        bytes.resize(values.size() * 2);
        for (std::size_t i = 0; i < values.size(); ++i) {
          const float f = static_cast<float>(values[i]);
          store_le(bytes.data() + 2 * i,
                   target == DType::F16 ? float_to_half_bits(f) : float_to_bfloat16_bits(f));
        }
        break;
      case DType::F32:
        bytes.resize(values.size() * 4);
        for (std::size_t i = 0; i < values.size(); ++i)
          store_le(bytes.data() + 4 * i, static_cast<float>(values[i]));
        break;
      case DType::F64:
        bytes.resize(values.size() * 8);
        for (std::size_t i = 0; i < values.size(); ++i)
          store_le(bytes.data() + 8 * i, static_cast<double>(values[i]));
        break;
      default:
        return make_error(ErrorCode::dtype_mismatch,
                          "tensor '" + name + "': cannot store floating-point values as " +
                              std::string(dtype_name(target)));
    }
    return add_raw(name, target, std::move(shape),
                   Span<const std::byte>(bytes.data(), bytes.size()));
  }

  /// Sets a `__metadata__` entry (replacing an earlier value for the same key).
  [[nodiscard]] VoidResult set_metadata(const std::string& key, const std::string& value) {
    if (!is_valid_utf8(key) || !is_valid_utf8(value))
      return make_error(ErrorCode::invalid_argument, "metadata key or value is not UTF-8");
    metadata_[key] = value;
    return Ok{};
  }

  /// Returns the complete file contents.
  [[nodiscard]] std::vector<std::byte> serialize() const {
    std::vector<const std::pair<const std::string, Entry>*> order;
    for (const auto& kv : tensors_) order.push_back(&kv);
    std::stable_sort(order.begin(), order.end(), [](const auto* a, const auto* b) {
      return alignment(a->second.dtype) >
             alignment(b->second.dtype);  // map order breaks ties by name
    });
    std::string header = "{";
    bool first = true;
    if (!metadata_.empty()) {
      header += "\"__metadata__\":{";
      bool f = true;
      for (const auto& kv : metadata_) {
        header += (f ? "" : ",") + json_quote(kv.first) + ":" + json_quote(kv.second);
        f = false;
      }
      header += "}";
      first = false;
    }
    std::uint64_t offset = 0;
    for (const auto* kv : order) {
      const Entry& e = kv->second;
      header += (first ? "" : ",") + json_quote(kv->first) + ":{\"dtype\":\"" +
                std::string(dtype_name(e.dtype)) + "\",\"shape\":[";
      for (std::size_t i = 0; i < e.shape.size(); ++i)
        header += (i ? "," : "") + std::to_string(e.shape[i]);
      header += "],\"data_offsets\":[" + std::to_string(offset) + "," +
                std::to_string(offset + e.bytes.size()) + "]}";
      offset += e.bytes.size();
      first = false;
    }
    header += "}";
    header.append((8 - header.size() % 8) % 8, ' ');
    std::vector<std::byte> out(8 + header.size());
    store_le(out.data(), static_cast<std::uint64_t>(header.size()));
    std::memcpy(out.data() + 8, header.data(), header.size());
    out.reserve(out.size() + to_size(offset));
    for (const auto* kv : order)
      out.insert(out.end(), kv->second.bytes.begin(), kv->second.bytes.end());
    return out;
  }

  /// Writes the file to `path` (replacing it). @returns io_error naming the path on failure.
  [[nodiscard]] VoidResult write_file(const std::string& path) const {
    const std::vector<std::byte> bytes = serialize();
    return write_bytes(path, Span<const std::byte>(bytes.data(), bytes.size()));
  }

 private:
  struct Entry {
    DType dtype = DType::F32;
    std::vector<std::uint64_t> shape;
    std::vector<std::byte> bytes;
  };
  static unsigned alignment(DType d) noexcept { return dtype_bits(d) >= 8 ? dtype_bits(d) / 8 : 1; }
  template <class T>
  static void store_le(std::byte* p, T v) noexcept {
    unsigned char b[sizeof(T)];
    std::memcpy(b, &v, sizeof(T));
    if (!detail::host_is_little_endian()) std::reverse(b, b + sizeof(T));
    std::memcpy(p, b, sizeof(T));
  }

  std::map<std::string, Entry> tensors_;
  std::map<std::string, std::string> metadata_;
};

}  // namespace adapt3r::io
