// SPDX-License-Identifier: MIT
// Error and Result<T>: how loading and construction (cold paths) report failure.
//
// Every loader returns Result<T>; nothing in the library throws unless the caller asks for it
// with value_or_throw() (available only when exceptions are enabled). This keeps every header
// usable from controllers built with -fno-exceptions -fno-rtti.
#pragma once

#include <optional>
#include <string>
#include <type_traits>
#include <utility>

#include "adapt3r/config.hpp"

#if ADAPT3R_HAS_EXCEPTIONS
#  include <stdexcept>
#endif

namespace adapt3r {

/// What went wrong while loading or constructing. The safetensors codes mirror the error names of
/// the Rust reference implementation (huggingface/safetensors `SafeTensorError`).
enum class ErrorCode : unsigned char {
  io_error,                    ///< the file could not be opened, mapped or read
  header_too_small,            ///< fewer than 8 bytes, or a header length below 2
  header_too_large,            ///< header length above 100 000 000 bytes
  invalid_header_length,       ///< header length points past the end of the file
  invalid_header,              ///< header is not UTF-8, not JSON, or not of the expected shape
  invalid_header_start,        ///< header does not start with '{' (after optional whitespace)
  duplicate_key,               ///< a tensor or metadata key appears twice
  unknown_dtype,               ///< a dtype string the format does not define
  tensor_invalid_info,         ///< shape × dtype size does not match the tensor's byte range
  invalid_offset,              ///< offsets not contiguous, overlapping, reversed or with gaps
  metadata_incomplete_buffer,  ///< the data buffer is not covered exactly (holes, trailing bytes)
  validation_overflow,         ///< an element or byte count overflows 64 bits
  misaligned_slice,            ///< a sub-byte dtype whose bit count is not a whole byte count
  tensor_not_found,            ///< a required tensor is missing
  unexpected_tensor,           ///< a tensor the model does not know
  shape_mismatch,              ///< a tensor has another shape than required
  dtype_mismatch,              ///< a tensor has a dtype that cannot be converted as required
  invalid_config,              ///< model metadata missing, malformed or inconsistent
  unsupported,                 ///< a valid configuration this library does not implement
  invalid_argument,            ///< a caller-supplied argument is out of range
};

/// Returns the enumerator's name ("invalid_offset", ...).
[[nodiscard]] constexpr const char* to_string(ErrorCode c) noexcept {
  switch (c) {
    case ErrorCode::io_error:
      return "io_error";
    case ErrorCode::header_too_small:
      return "header_too_small";
    case ErrorCode::header_too_large:
      return "header_too_large";
    case ErrorCode::invalid_header_length:
      return "invalid_header_length";
    case ErrorCode::invalid_header:
      return "invalid_header";
    case ErrorCode::invalid_header_start:
      return "invalid_header_start";
    case ErrorCode::duplicate_key:
      return "duplicate_key";
    case ErrorCode::unknown_dtype:
      return "unknown_dtype";
    case ErrorCode::tensor_invalid_info:
      return "tensor_invalid_info";
    case ErrorCode::invalid_offset:
      return "invalid_offset";
    case ErrorCode::metadata_incomplete_buffer:
      return "metadata_incomplete_buffer";
    case ErrorCode::validation_overflow:
      return "validation_overflow";
    case ErrorCode::misaligned_slice:
      return "misaligned_slice";
    case ErrorCode::tensor_not_found:
      return "tensor_not_found";
    case ErrorCode::unexpected_tensor:
      return "unexpected_tensor";
    case ErrorCode::shape_mismatch:
      return "shape_mismatch";
    case ErrorCode::dtype_mismatch:
      return "dtype_mismatch";
    case ErrorCode::invalid_config:
      return "invalid_config";
    case ErrorCode::unsupported:
      return "unsupported";
    case ErrorCode::invalid_argument:
      return "invalid_argument";
  }
  return "unknown";
}

/// A load/construction failure: a code for programs and a message for people that names what is
/// wrong, with expected and actual values ("tensor 'encoder.queries': expected shape [4, 256],
/// got [4, 128]").
struct Error {
  ErrorCode code = ErrorCode::invalid_argument;
  std::string message;

  /// Returns "code: message".
  [[nodiscard]] std::string what() const { return std::string(to_string(code)) + ": " + message; }
};

#if ADAPT3R_HAS_EXCEPTIONS
/// Thrown only by the convenience wrappers (Result::value_or_throw and the load_* helpers that
/// call it); carries the Error it was made from.
class Exception : public std::runtime_error {
 public:
  explicit Exception(Error e) : std::runtime_error(e.what()), error_(std::move(e)) {}
  [[nodiscard]] const Error& error() const noexcept { return error_; }
  [[nodiscard]] ErrorCode code() const noexcept { return error_.code; }

 private:
  Error error_;
};
#endif

/// Either a T or an Error. [[nodiscard]]: ignoring a load result is a bug.
template <class T>
class [[nodiscard]] Result {
  static_assert(!std::is_reference_v<T>, "adapt3r::Result: T must not be a reference");

 public:
  Result(T value) : value_(std::move(value)) {}      // NOLINT: implicit by design
  Result(Error error) : error_(std::move(error)) {}  // NOLINT: implicit by design

  [[nodiscard]] bool ok() const noexcept { return value_.has_value(); }
  explicit operator bool() const noexcept { return ok(); }

  /// @pre ok()
  [[nodiscard]] T& value() & noexcept {
    ADAPT3R_ASSERT(ok(), "Result::value: called on an error");
    return *value_;
  }
  /// @pre ok()
  [[nodiscard]] const T& value() const& noexcept {
    ADAPT3R_ASSERT(ok(), "Result::value: called on an error");
    return *value_;
  }
  /// @pre ok()
  [[nodiscard]] T&& value() && noexcept {
    ADAPT3R_ASSERT(ok(), "Result::value: called on an error");
    return std::move(*value_);
  }
  /// @pre !ok()
  [[nodiscard]] const Error& error() const noexcept {
    ADAPT3R_ASSERT(!ok(), "Result::error: called on a value");
    return error_;
  }

#if ADAPT3R_HAS_EXCEPTIONS
  /// Returns the value. @throws adapt3r::Exception carrying the error.
  [[nodiscard]] T value_or_throw() && {
    if (!ok()) throw Exception(std::move(error_));
    return std::move(*value_);
  }
#endif

 private:
  std::optional<T> value_;
  Error error_;
};

/// Result of an operation with no value.
struct Ok {};
using VoidResult = Result<Ok>;

/// Moves r's value into dst, or returns r's error (a VoidResult, for code that goes on or collects
/// errors; loaders propagate with ADAPT3R_TRY below).
template <class T>
[[nodiscard]] VoidResult move_into(T& dst, Result<T> r) {
  if (!r) return r.error();
  dst = std::move(r).value();
  return Ok{};
}

// Error propagation in loaders (functions returning any Result<U>):
//   ADAPT3R_TRY(auto cfg, root.object("normalizer"));  declares cfg = the value, or returns the error
//   ADAPT3R_TRY(layer.weight, ws.load_vector(...));      assigns an existing object instead
//   ADAPT3R_RETURN_IF_ERROR(check_shape(t, dims));       a VoidResult (or any Result) that must be ok
// Each expands to several statements, so it stands where a statement may, not as the body of an
// unbraced if/for. The expression is evaluated once; commas in it need no extra parentheses.
#define ADAPT3R_TRY(lhs, ...) \
  ADAPT3R_TRY_IMPL_(ADAPT3R_TRY_CAT_(adapt3r_try_, __LINE__), lhs, __VA_ARGS__)
#define ADAPT3R_RETURN_IF_ERROR(...)                                    \
  do {                                                                  \
    if (auto adapt3r_try_status_ = (__VA_ARGS__); !adapt3r_try_status_) \
      return adapt3r_try_status_.error();                               \
  } while (false)
#define ADAPT3R_TRY_CAT_(a, b) ADAPT3R_TRY_CAT2_(a, b)
#define ADAPT3R_TRY_CAT2_(a, b) a##b
#define ADAPT3R_TRY_IMPL_(tmp, lhs, ...) \
  auto tmp = (__VA_ARGS__);              \
  if (!tmp) return tmp.error();          \
  lhs = std::move(tmp).value()

/// Builds an Error; a small helper so call sites read `return make_error(code, msg);`.
[[nodiscard]] inline Error make_error(ErrorCode code, std::string message) {
  return Error{code, std::move(message)};
}

}  // namespace adapt3r
