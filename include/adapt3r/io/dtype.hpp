// SPDX-License-Identifier: MIT
// DType: the element types of the safetensors format, their names and sizes.
#pragma once

#include <cstdint>
#include <string_view>

namespace adapt3r::io {

/// Every dtype the safetensors format defines (huggingface/safetensors `Dtype`). Sub-byte and
/// 8-bit float types are recognised and validated but cannot be converted to numbers here.
enum class DType : std::uint8_t {
  BOOL,
  F4,
  F6_E2M3,
  F6_E3M2,
  U8,
  I8,
  F8_E5M2,
  F8_E4M3,
  F8_E8M0,
  F8_E4M3FNUZ,
  F8_E5M2FNUZ,
  I16,
  U16,
  F16,
  BF16,
  I32,
  U32,
  F32,
  C64,
  F64,
  I64,
  U64,
};

namespace detail {
struct DTypeEntry {
  DType dtype;
  std::string_view name;
  unsigned bits;
};
inline constexpr DTypeEntry kDTypeTable[] = {
    {DType::BOOL, "BOOL", 8},
    {DType::F4, "F4", 4},
    {DType::F6_E2M3, "F6_E2M3", 6},
    {DType::F6_E3M2, "F6_E3M2", 6},
    {DType::U8, "U8", 8},
    {DType::I8, "I8", 8},
    {DType::F8_E5M2, "F8_E5M2", 8},
    {DType::F8_E4M3, "F8_E4M3", 8},
    {DType::F8_E8M0, "F8_E8M0", 8},
    {DType::F8_E4M3FNUZ, "F8_E4M3FNUZ", 8},
    {DType::F8_E5M2FNUZ, "F8_E5M2FNUZ", 8},
    {DType::I16, "I16", 16},
    {DType::U16, "U16", 16},
    {DType::F16, "F16", 16},
    {DType::BF16, "BF16", 16},
    {DType::I32, "I32", 32},
    {DType::U32, "U32", 32},
    {DType::F32, "F32", 32},
    {DType::C64, "C64", 64},
    {DType::F64, "F64", 64},
    {DType::I64, "I64", 64},
    {DType::U64, "U64", 64},
};
}  // namespace detail

/// Returns the dtype's name as written in safetensors headers ("F32", "BF16", ...).
[[nodiscard]] constexpr std::string_view dtype_name(DType d) noexcept {
  for (const auto& e : detail::kDTypeTable)
    if (e.dtype == d) return e.name;
  return "?";
}

/// Returns the size of one element in bits (4 for F4, 6 for F6_*, 8·bytes otherwise).
[[nodiscard]] constexpr unsigned dtype_bits(DType d) noexcept {
  for (const auto& e : detail::kDTypeTable)
    if (e.dtype == d) return e.bits;
  return 0;
}

/// Parses a dtype name; returns false (leaving `out` untouched) for an unknown name.
[[nodiscard]] constexpr bool parse_dtype(std::string_view name, DType& out) noexcept {
  for (const auto& e : detail::kDTypeTable)
    if (e.name == name) {
      out = e.dtype;
      return true;
    }
  return false;
}

/// True for the dtypes that convert to float/double: F16, BF16, F32, F64.
[[nodiscard]] constexpr bool is_float_dtype(DType d) noexcept {
  return d == DType::F16 || d == DType::BF16 || d == DType::F32 || d == DType::F64;
}

/// True for BOOL and the integer dtypes, which read into integer types.
[[nodiscard]] constexpr bool is_integer_dtype(DType d) noexcept {
  switch (d) {
    case DType::BOOL:
    case DType::U8:
    case DType::I8:
    case DType::I16:
    case DType::U16:
    case DType::I32:
    case DType::U32:
    case DType::I64:
    case DType::U64:
      return true;
    default:
      return false;
  }
}

/// The dtype whose elements have the C++ type T (float → F32, std::int64_t → I64, bool → BOOL).
template <class T>
struct dtype_of;
template <>
struct dtype_of<bool> {
  static constexpr DType value = DType::BOOL;
};
template <>
struct dtype_of<std::uint8_t> {
  static constexpr DType value = DType::U8;
};
template <>
struct dtype_of<std::int8_t> {
  static constexpr DType value = DType::I8;
};
template <>
struct dtype_of<std::uint16_t> {
  static constexpr DType value = DType::U16;
};
template <>
struct dtype_of<std::int16_t> {
  static constexpr DType value = DType::I16;
};
template <>
struct dtype_of<std::uint32_t> {
  static constexpr DType value = DType::U32;
};
template <>
struct dtype_of<std::int32_t> {
  static constexpr DType value = DType::I32;
};
template <>
struct dtype_of<std::uint64_t> {
  static constexpr DType value = DType::U64;
};
template <>
struct dtype_of<std::int64_t> {
  static constexpr DType value = DType::I64;
};
template <>
struct dtype_of<float> {
  static constexpr DType value = DType::F32;
};
template <>
struct dtype_of<double> {
  static constexpr DType value = DType::F64;
};
template <class T>
inline constexpr DType dtype_of_v = dtype_of<T>::value;

}  // namespace adapt3r::io
