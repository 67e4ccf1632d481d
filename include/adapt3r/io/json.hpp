// SPDX-License-Identifier: MIT
// A small, bounded, strict JSON reader (RFC 8259) for safetensors headers and model metadata.
//
// Why our own: headers are untrusted input, so the parser must bound its depth and size, reject
// duplicate keys, validate UTF-8, keep integers exact up to 2^64-1 and work without exceptions;
// the JSON libraries Debian ships throw (nlohmann) or bring a second dependency for 600 lines.
// It builds a DOM (allocates): use it on cold paths only.
#pragma once

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <numeric>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include <locale>
#include <sstream>

#include "adapt3r/core/index.hpp"
#include "adapt3r/core/result.hpp"

namespace adapt3r::io {

/// Bounds applied while parsing untrusted JSON.
struct JsonLimits {
  std::size_t max_depth = 64;           ///< nesting of arrays/objects
  std::size_t max_bytes = 100'000'000;  ///< input size (the safetensors header limit)
};

/// One JSON value. Objects keep their members in document order; keys are unique (the parser
/// rejects duplicates).
class JsonValue {
 public:
  enum class Kind : std::uint8_t { null, boolean, number, string, array, object };

  JsonValue() = default;

  [[nodiscard]] Kind kind() const noexcept { return kind_; }
  [[nodiscard]] bool is_null() const noexcept { return kind_ == Kind::null; }
  [[nodiscard]] bool is_bool() const noexcept { return kind_ == Kind::boolean; }
  [[nodiscard]] bool is_number() const noexcept { return kind_ == Kind::number; }
  [[nodiscard]] bool is_string() const noexcept { return kind_ == Kind::string; }
  [[nodiscard]] bool is_array() const noexcept { return kind_ == Kind::array; }
  [[nodiscard]] bool is_object() const noexcept { return kind_ == Kind::object; }

  /// True for a number written as an integer (no fraction, no exponent) that fits in uint64.
  [[nodiscard]] bool is_uint() const noexcept {
    return kind_ == Kind::number && exact_ && !negative_;
  }
  /// True for a number written as an integer that fits in int64.
  [[nodiscard]] bool is_int() const noexcept {
    return kind_ == Kind::number && exact_ &&
           (negative_ ? magnitude_ <= (std::uint64_t{1} << 63)
                      : magnitude_ <= static_cast<std::uint64_t>(INT64_MAX));
  }

  [[nodiscard]] bool as_bool() const noexcept { return boolean_; }
  [[nodiscard]] double as_double() const noexcept { return number_; }
  /// @pre is_uint()
  [[nodiscard]] std::uint64_t as_uint() const noexcept { return magnitude_; }
  /// @pre is_int()
  [[nodiscard]] std::int64_t as_int() const noexcept {
    if (!negative_) return static_cast<std::int64_t>(magnitude_);
    return magnitude_ == (std::uint64_t{1} << 63) ? INT64_MIN
                                                  : -static_cast<std::int64_t>(magnitude_);
  }
  [[nodiscard]] const std::string& as_string() const noexcept { return string_; }

  /// Array elements (empty for non-arrays).
  [[nodiscard]] const std::vector<JsonValue>& items() const noexcept { return values_; }
  /// Object members: keys()[i] names values()[i] (empty for non-objects).
  [[nodiscard]] const std::vector<std::string>& keys() const noexcept { return keys_; }
  [[nodiscard]] const std::vector<JsonValue>& values() const noexcept { return values_; }
  [[nodiscard]] std::size_t size() const noexcept { return values_.size(); }

  /// Returns the member named `key`, or nullptr (also for non-objects). Linear in size().
  [[nodiscard]] const JsonValue* find(std::string_view key) const noexcept {
    for (std::size_t i = 0; i < keys_.size(); ++i)
      if (keys_[i] == key) return &values_[i];
    return nullptr;
  }

 private:
  friend class JsonParser;
  Kind kind_ = Kind::null;
  bool boolean_ = false;
  bool exact_ = false;
  bool negative_ = false;
  std::uint64_t magnitude_ = 0;
  double number_ = 0.0;
  std::string string_;
  std::vector<std::string> keys_;
  std::vector<JsonValue> values_;
};

/// Returns true if `s` is well-formed UTF-8 (no overlong forms, no surrogates, ≤ U+10FFFF).
[[nodiscard]] inline bool is_valid_utf8(std::string_view s) noexcept {
  const auto* p = reinterpret_cast<const unsigned char*>(s.data());
  const auto* end = p + s.size();
  while (p < end) {
    const unsigned c = *p;
    if (c < 0x80) {
      ++p;
      continue;
    }
    std::size_t n;
    unsigned lo = 0x80, hi = 0xbf;  // allowed range of the second byte
    if (c >= 0xc2 && c <= 0xdf) {
      n = 1;
    } else if (c >= 0xe0 && c <= 0xef) {
      n = 2;
      if (c == 0xe0) lo = 0xa0;
      if (c == 0xed) hi = 0x9f;  // no UTF-16 surrogates
    } else if (c >= 0xf0 && c <= 0xf4) {
      n = 3;
      if (c == 0xf0) lo = 0x90;
      if (c == 0xf4) hi = 0x8f;  // ≤ U+10FFFF
    } else {
      return false;
    }
    if (to_size(end - p) <= n) return false;
    if (p[1] < lo || p[1] > hi) return false;
    for (std::size_t k = 2; k <= n; ++k)
      if ((p[k] & 0xc0u) != 0x80u) return false;
    p += n + 1;
  }
  return true;
}

/// Returns `s` as a JSON string literal (quotes included; control characters escaped).
[[nodiscard]] inline std::string json_quote(std::string_view s) {
  std::string out;
  out.reserve(s.size() + 2);
  out.push_back('"');
  for (const char ch : s) {
    const auto c = static_cast<unsigned char>(ch);
    switch (c) {
      case '"':
        out += "\\\"";
        break;
      case '\\':
        out += "\\\\";
        break;
      case '\n':
        out += "\\n";
        break;
      case '\r':
        out += "\\r";
        break;
      case '\t':
        out += "\\t";
        break;
      case '\b':
        out += "\\b";
        break;
      case '\f':
        out += "\\f";
        break;
      default:
        if (c < 0x20) {
          static constexpr char hex[] = "0123456789abcdef";
          out += "\\u00";
          out.push_back(hex[c >> 4]);
          out.push_back(hex[c & 15u]);
        } else {
          out.push_back(ch);
        }
    }
  }
  out.push_back('"');
  return out;
}

/// Recursive-descent parser behind parse_json; not part of the API.
class JsonParser {
 public:
  JsonParser(std::string_view text, const JsonLimits& limits) : text_(text), limits_(limits) {}

  Result<JsonValue> run() {
    if (text_.size() > limits_.max_bytes)
      return fail("input of " + std::to_string(text_.size()) + " bytes exceeds the limit of " +
                  std::to_string(limits_.max_bytes));
    if (!is_valid_utf8(text_)) return fail("input is not valid UTF-8");
    JsonValue root;
    skip_ws();
    if (!parse_value(root, 0)) return make_error(code_, error_);
    skip_ws();
    if (pos_ != text_.size()) return fail("unexpected trailing characters");
    return root;
  }

 private:
  Error fail(std::string what) const {
    return make_error(ErrorCode::invalid_header,
                      "JSON: " + what + " at byte " + std::to_string(pos_));
  }
  bool set_error(std::string what, ErrorCode code = ErrorCode::invalid_header) {
    if (error_.empty()) {
      error_ = "JSON: " + what + " at byte " + std::to_string(pos_);
      code_ = code;
    }
    return false;
  }
  void skip_ws() noexcept {
    while (pos_ < text_.size() && (text_[pos_] == ' ' || text_[pos_] == '\t' ||
                                   text_[pos_] == '\n' || text_[pos_] == '\r'))
      ++pos_;
  }
  bool literal(std::string_view word) {
    if (text_.substr(pos_, word.size()) != word) return set_error("invalid literal");
    pos_ += word.size();
    return true;
  }

  bool parse_value(JsonValue& v, std::size_t depth) {
    if (pos_ >= text_.size()) return set_error("unexpected end of input");
    switch (text_[pos_]) {
      case '{':
        return parse_object(v, depth + 1);
      case '[':
        return parse_array(v, depth + 1);
      case '"':
        v.kind_ = JsonValue::Kind::string;
        return parse_string(v.string_);
      case 't':
        v.kind_ = JsonValue::Kind::boolean;
        v.boolean_ = true;
        return literal("true");
      case 'f':
        v.kind_ = JsonValue::Kind::boolean;
        v.boolean_ = false;
        return literal("false");
      case 'n':
        v.kind_ = JsonValue::Kind::null;
        return literal("null");
      default:
        return parse_number(v);
    }
  }

  bool parse_object(JsonValue& v, std::size_t depth) {
    if (depth > limits_.max_depth) return set_error("nesting deeper than the limit");
    v.kind_ = JsonValue::Kind::object;
    ++pos_;
    skip_ws();
    if (pos_ < text_.size() && text_[pos_] == '}') {
      ++pos_;
      return true;
    }
    for (;;) {
      skip_ws();
      if (pos_ >= text_.size() || text_[pos_] != '"') return set_error("expected a string key");
      std::string key;
      if (!parse_string(key)) return false;
      skip_ws();
      if (pos_ >= text_.size() || text_[pos_] != ':') return set_error("expected ':'");
      ++pos_;
      skip_ws();
      v.keys_.push_back(std::move(key));
      v.values_.emplace_back();
      if (!parse_value(v.values_.back(), depth)) return false;
      skip_ws();
      if (pos_ < text_.size() && text_[pos_] == ',') {
        ++pos_;
        continue;
      }
      if (pos_ < text_.size() && text_[pos_] == '}') {
        ++pos_;
        break;
      }
      return set_error("expected ',' or '}'");
    }
    // Duplicate keys are ambiguous (which one wins differs between parsers): reject them.
    std::vector<std::size_t> order(v.keys_.size());
    std::iota(order.begin(), order.end(), std::size_t{0});
    std::sort(order.begin(), order.end(),
              [&](std::size_t a, std::size_t b) { return v.keys_[a] < v.keys_[b]; });
    for (std::size_t i = 1; i < order.size(); ++i)
      if (v.keys_[order[i]] == v.keys_[order[i - 1]])
        return set_error("duplicate key " + json_quote(v.keys_[order[i]]),
                         ErrorCode::duplicate_key);
    return true;
  }

  bool parse_array(JsonValue& v, std::size_t depth) {
    if (depth > limits_.max_depth) return set_error("nesting deeper than the limit");
    v.kind_ = JsonValue::Kind::array;
    ++pos_;
    skip_ws();
    if (pos_ < text_.size() && text_[pos_] == ']') {
      ++pos_;
      return true;
    }
    for (;;) {
      skip_ws();
      v.values_.emplace_back();
      if (!parse_value(v.values_.back(), depth)) return false;
      skip_ws();
      if (pos_ < text_.size() && text_[pos_] == ',') {
        ++pos_;
        continue;
      }
      if (pos_ < text_.size() && text_[pos_] == ']') {
        ++pos_;
        return true;
      }
      return set_error("expected ',' or ']'");
    }
  }

  static int hex_digit(char c) noexcept {
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    return -1;
  }
  bool read_hex4(unsigned& out) {
    if (text_.size() - pos_ < 4) return set_error("truncated \\u escape");
    out = 0;
    for (int k = 0; k < 4; ++k) {
      const int d = hex_digit(text_[pos_++]);
      if (d < 0) return set_error("invalid \\u escape");
      out = out * 16u + static_cast<unsigned>(d);
    }
    return true;
  }
  static void append_utf8(std::string& s, unsigned cp) {
    if (cp < 0x80) {
      s.push_back(static_cast<char>(cp));
    } else if (cp < 0x800) {
      s.push_back(static_cast<char>(0xc0u | (cp >> 6)));
      s.push_back(static_cast<char>(0x80u | (cp & 0x3fu)));
    } else if (cp < 0x10000) {
      s.push_back(static_cast<char>(0xe0u | (cp >> 12)));
      s.push_back(static_cast<char>(0x80u | ((cp >> 6) & 0x3fu)));
      s.push_back(static_cast<char>(0x80u | (cp & 0x3fu)));
    } else {
      s.push_back(static_cast<char>(0xf0u | (cp >> 18)));
      s.push_back(static_cast<char>(0x80u | ((cp >> 12) & 0x3fu)));
      s.push_back(static_cast<char>(0x80u | ((cp >> 6) & 0x3fu)));
      s.push_back(static_cast<char>(0x80u | (cp & 0x3fu)));
    }
  }

  bool parse_string(std::string& out) {
    ++pos_;  // opening quote
    for (;;) {
      if (pos_ >= text_.size()) return set_error("unterminated string");
      const char c = text_[pos_];
      if (c == '"') {
        ++pos_;
        return true;
      }
      if (static_cast<unsigned char>(c) < 0x20) return set_error("control character in string");
      if (c != '\\') {
        out.push_back(c);
        ++pos_;
        continue;
      }
      ++pos_;
      if (pos_ >= text_.size()) return set_error("unterminated escape");
      const char e = text_[pos_++];
      switch (e) {
        case '"':
          out.push_back('"');
          break;
        case '\\':
          out.push_back('\\');
          break;
        case '/':
          out.push_back('/');
          break;
        case 'b':
          out.push_back('\b');
          break;
        case 'f':
          out.push_back('\f');
          break;
        case 'n':
          out.push_back('\n');
          break;
        case 'r':
          out.push_back('\r');
          break;
        case 't':
          out.push_back('\t');
          break;
        case 'u': {
          unsigned cp = 0;
          if (!read_hex4(cp)) return false;
          if (cp >= 0xdc00 && cp <= 0xdfff) return set_error("lone low surrogate in \\u escape");
          if (cp >= 0xd800 && cp <= 0xdbff) {
            if (text_.substr(pos_, 2) != "\\u")
              return set_error("lone high surrogate in \\u escape");
            pos_ += 2;
            unsigned low = 0;
            if (!read_hex4(low)) return false;
            if (low < 0xdc00 || low > 0xdfff) return set_error("invalid surrogate pair");
            cp = 0x10000u + ((cp - 0xd800u) << 10) + (low - 0xdc00u);
          }
          append_utf8(out, cp);
          break;
        }
        default:
          return set_error("invalid escape");
      }
    }
  }

  bool parse_number(JsonValue& v) {
    const std::size_t start = pos_;
    v.kind_ = JsonValue::Kind::number;
    if (pos_ < text_.size() && text_[pos_] == '-') {
      v.negative_ = true;
      ++pos_;
    }
    auto digit = [&](std::size_t i) {
      return i < text_.size() && text_[i] >= '0' && text_[i] <= '9';
    };
    if (!digit(pos_)) return set_error("invalid value");
    bool overflow = false;
    std::uint64_t m = 0;
    if (text_[pos_] == '0') {
      ++pos_;
    } else {
      while (digit(pos_)) {
        const auto d = static_cast<std::uint64_t>(text_[pos_] - '0');
        if (m > (UINT64_MAX - d) / 10) overflow = true;
        m = m * 10 + d;
        ++pos_;
      }
    }
    bool integral = true;
    if (pos_ < text_.size() && text_[pos_] == '.') {
      integral = false;
      ++pos_;
      if (!digit(pos_)) return set_error("invalid number");
      while (digit(pos_)) ++pos_;
    }
    if (pos_ < text_.size() && (text_[pos_] == 'e' || text_[pos_] == 'E')) {
      integral = false;
      ++pos_;
      if (pos_ < text_.size() && (text_[pos_] == '+' || text_[pos_] == '-')) ++pos_;
      if (!digit(pos_)) return set_error("invalid number");
      while (digit(pos_)) ++pos_;
    }
    v.exact_ = integral && !overflow;
    v.magnitude_ = v.exact_ ? m : 0;
    const std::string_view lit = text_.substr(start, pos_ - start);
    // Locale-independent and correctly rounded (strtod underneath); out of range gives ±DBL_MAX
    // (std::num_get's rule), so a literal such as 1e999 is a finite, huge number for the readers to bound.
    std::istringstream is{std::string(lit)};
    is.imbue(std::locale::classic());
    is >> v.number_;
    return true;
  }

  std::string_view text_;
  JsonLimits limits_;
  std::size_t pos_ = 0;
  std::string error_;
  ErrorCode code_ = ErrorCode::invalid_header;
};

/// Parses `text` as one JSON value. Errors (code invalid_header, or duplicate_key) give the byte
/// offset. Never throws (allocation failure aside).
[[nodiscard]] inline Result<JsonValue> parse_json(std::string_view text,
                                                  const JsonLimits& limits = {}) {
  return JsonParser(text, limits).run();
}

}  // namespace adapt3r::io
