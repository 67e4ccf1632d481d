// SPDX-License-Identifier: MIT
// ConfigReader: typed, path-named access to a model's JSON configuration (`adapt3r.config`).
//
// Every getter returns a Result whose error names the full path of the field and what was
// expected ("adapt3r.config: 'encoder.hidden_dim' must be an integer in [6, 4096], got 60.5"), so
// a malformed or hand-edited model file is diagnosed at load, never at run time.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "adapt3r/core/result.hpp"
#include "adapt3r/io/json.hpp"

namespace adapt3r::model {

/// A view of one JSON object inside a configuration, with the dotted path that leads to it.
class ConfigReader {
 public:
  ConfigReader(const io::JsonValue& object, std::string path, std::string source = "adapt3r.config")
      : object_(&object), path_(std::move(path)), source_(std::move(source)) {}

  /// True if the object has member `key`.
  [[nodiscard]] bool has(std::string_view key) const noexcept {
    return object_->find(key) != nullptr;
  }

  /// The nested object `key`.
  [[nodiscard]] Result<ConfigReader> object(std::string_view key) const {
    ADAPT3R_TRY(auto v, member(key));
    if (!v->is_object()) return type_error(key, "an object");
    return ConfigReader(*v, full(key), source_);
  }

  /// Integer member `key` within [lo, hi].
  [[nodiscard]] Result<std::int64_t> integer(std::string_view key, std::int64_t lo = INT64_MIN,
                                             std::int64_t hi = INT64_MAX) const {
    ADAPT3R_TRY(auto v, member(key));
    if (!v->is_int() || v->as_int() < lo || v->as_int() > hi)
      return range_error(
          key, "an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]", *v);
    return v->as_int();
  }
  /// Integer member `key`, or `fallback` when absent.
  [[nodiscard]] Result<std::int64_t> integer_or(std::string_view key, std::int64_t fallback,
                                                std::int64_t lo = INT64_MIN,
                                                std::int64_t hi = INT64_MAX) const {
    if (!has(key)) return fallback;
    return integer(key, lo, hi);
  }

  /// Finite number member `key`.
  [[nodiscard]] Result<double> number(std::string_view key) const {
    ADAPT3R_TRY(auto v, member(key));
    if (!v->is_number() || !(v->as_double() == v->as_double())) return type_error(key, "a number");
    return v->as_double();
  }

  /// Boolean member `key`, or `fallback` when absent.
  [[nodiscard]] Result<bool> boolean_or(std::string_view key, bool fallback) const {
    const io::JsonValue* v = object_->find(key);
    if (!v) return fallback;
    if (!v->is_bool()) return type_error(key, "true or false");
    return v->as_bool();
  }
  /// Boolean member `key`.
  [[nodiscard]] Result<bool> boolean(std::string_view key) const {
    ADAPT3R_TRY(auto v, member(key));
    if (!v->is_bool()) return type_error(key, "true or false");
    return v->as_bool();
  }

  /// String member `key`.
  [[nodiscard]] Result<std::string> string(std::string_view key) const {
    ADAPT3R_TRY(auto v, member(key));
    if (!v->is_string()) return type_error(key, "a string");
    return v->as_string();
  }
  /// String member `key` that must be one of `choices`.
  [[nodiscard]] Result<std::string> choice(std::string_view key,
                                           const std::vector<std::string>& choices) const {
    ADAPT3R_TRY(auto s, string(key));
    for (const auto& c : choices)
      if (c == s) return s;
    std::string list;
    for (const auto& c : choices) list += (list.empty() ? "'" : ", '") + c + "'";
    return make_error(ErrorCode::invalid_config, source_ + ": '" + full(key) + "' must be one of " +
                                                     list + ", got '" + s + "'");
  }

  /// Array of strings member `key`.
  [[nodiscard]] Result<std::vector<std::string>> strings(std::string_view key) const {
    ADAPT3R_TRY(auto v, member(key));
    if (!v->is_array()) return type_error(key, "an array of strings");
    std::vector<std::string> out;
    for (const auto& e : v->items()) {
      if (!e.is_string()) return type_error(key, "an array of strings");
      out.push_back(e.as_string());
    }
    return out;
  }
  /// Array of integers member `key`, each within [lo, hi].
  [[nodiscard]] Result<std::vector<std::int64_t>> integers(std::string_view key,
                                                           std::int64_t lo = INT64_MIN,
                                                           std::int64_t hi = INT64_MAX) const {
    ADAPT3R_TRY(auto v, member(key));
    if (!v->is_array()) return type_error(key, "an array of integers");
    std::vector<std::int64_t> out;
    for (const auto& e : v->items()) {
      if (!e.is_int() || e.as_int() < lo || e.as_int() > hi)
        return range_error(
            key, "an array of integers in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]",
            e);
      out.push_back(e.as_int());
    }
    return out;
  }

  [[nodiscard]] const std::string& path() const noexcept { return path_; }
  [[nodiscard]] const io::JsonValue& json() const noexcept { return *object_; }

  /// Returns an invalid_config error about field `key` (for checks done by the caller).
  [[nodiscard]] Error invalid(std::string_view key, const std::string& what) const {
    return make_error(ErrorCode::invalid_config, source_ + ": '" + full(key) + "' " + what);
  }
  /// Returns an unsupported error about field `key`: valid, but not implemented by the runtime.
  [[nodiscard]] Error unsupported(std::string_view key, const std::string& what) const {
    return make_error(ErrorCode::unsupported, source_ + ": '" + full(key) + "' " + what);
  }

 private:
  [[nodiscard]] std::string full(std::string_view key) const {
    return path_.empty() ? std::string(key) : path_ + "." + std::string(key);
  }
  [[nodiscard]] Result<const io::JsonValue*> member(std::string_view key) const {
    if (const io::JsonValue* v = object_->find(key)) return v;
    return make_error(ErrorCode::invalid_config, source_ + ": missing field '" + full(key) + "'");
  }
  [[nodiscard]] Error type_error(std::string_view key, const std::string& expected) const {
    return make_error(ErrorCode::invalid_config,
                      source_ + ": '" + full(key) + "' must be " + expected);
  }
  [[nodiscard]] Error range_error(std::string_view key, const std::string& expected,
                                  const io::JsonValue& got) const {
    std::string shown = got.is_number() ? (got.is_int() ? std::to_string(got.as_int())
                                                        : std::to_string(got.as_double()))
                                        : "a non-number";
    return make_error(ErrorCode::invalid_config,
                      source_ + ": '" + full(key) + "' must be " + expected + ", got " + shown);
  }

  const io::JsonValue* object_;
  std::string path_;
  std::string source_;
};

}  // namespace adapt3r::model
