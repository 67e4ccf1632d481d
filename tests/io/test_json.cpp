// SPDX-License-Identifier: MIT
// json.hpp: strict, bounded parsing of untrusted JSON.
#include <doctest/doctest.h>

#include <string>

#include "adapt3r/io/json.hpp"

using adapt3r::ErrorCode;
using adapt3r::io::parse_json;

TEST_CASE("json: parses nested documents and keeps member order") {
  auto r = parse_json(R"( {"b": [1, -2, 3.5e2, true, null], "a": {"s": "x\u00e9\n"}} )");
  REQUIRE(r.ok());
  const auto& v = r.value();
  REQUIRE(v.is_object());
  CHECK(v.keys()[0] == "b");
  const auto* b = v.find("b");
  REQUIRE(b);
  CHECK(b->items()[0].as_uint() == 1);
  CHECK(b->items()[1].as_int() == -2);
  CHECK_FALSE(b->items()[1].is_uint());
  CHECK(b->items()[2].as_double() == 350.0);
  CHECK_FALSE(b->items()[2].is_uint());
  CHECK(b->items()[3].as_bool());
  CHECK(b->items()[4].is_null());
  CHECK(v.find("a")->find("s")->as_string() == "x\xc3\xa9\n");
}

TEST_CASE("json: integers are exact up to 2^64-1 and flagged when they overflow") {
  auto r = parse_json("[18446744073709551615, 18446744073709551616, -9223372036854775808, 0.1]");
  REQUIRE(r.ok());
  const auto& a = r.value().items();
  CHECK(a[0].is_uint());
  CHECK(a[0].as_uint() == 18446744073709551615ull);
  CHECK_FALSE(a[1].is_uint());
  CHECK(a[2].is_int());
  CHECK(a[2].as_int() == INT64_MIN);
  CHECK(a[3].as_double() == 0.1);
}

TEST_CASE("json: surrogate pairs decode to one code point; lone surrogates are errors") {
  auto ok = parse_json(R"("\ud83d\ude00")");
  REQUIRE(ok.ok());
  CHECK(ok.value().as_string() == "\xf0\x9f\x98\x80");
  CHECK_FALSE(parse_json(R"("\ud83d")").ok());
  CHECK_FALSE(parse_json(R"("\ude00")").ok());
}

TEST_CASE("json: malformed input is rejected with a byte offset") {
  const char* bad[] = {"",       "{",       "{\"a\":}", "[1,]",    "{\"a\" 1}", "01",
                       "1.",     "-",       "tru",      "\"a",     "[1 2]",     "{} x",
                       "\"\t\"", "{'a':1}", "[1e]",     "\"\\x\"", "nul",       "+1"};
  for (const char* s : bad) {
    CAPTURE(s);
    auto r = parse_json(s);
    REQUIRE_FALSE(r.ok());
    CHECK(r.error().code == ErrorCode::invalid_header);
    CHECK(r.error().message.find("at byte") != std::string::npos);
  }
}

TEST_CASE("json: duplicate keys are rejected") {
  auto r = parse_json(R"({"a": 1, "b": 2, "a": 3})");
  REQUIRE_FALSE(r.ok());
  CHECK(r.error().code == ErrorCode::duplicate_key);
  CHECK(r.error().message.find("\"a\"") != std::string::npos);
}

TEST_CASE("json: nesting and size are bounded") {
  std::string deep(100, '[');
  deep += std::string(100, ']');
  auto r = parse_json(deep);
  REQUIRE_FALSE(r.ok());
  CHECK(r.error().message.find("nesting") != std::string::npos);
  adapt3r::io::JsonLimits small;
  small.max_bytes = 4;
  CHECK_FALSE(parse_json("[1, 2]", small).ok());
  CHECK(parse_json(std::string(64, '[') + std::string(64, ']')).ok());
}

TEST_CASE("json: invalid UTF-8 is rejected") {
  CHECK_FALSE(parse_json("\"\xc0\xaf\"").ok());          // overlong '/'
  CHECK_FALSE(parse_json("\"\xed\xa0\x80\"").ok());      // encoded surrogate
  CHECK_FALSE(parse_json("\"\xf4\x90\x80\x80\"").ok());  // above U+10FFFF
  CHECK_FALSE(parse_json("\"\xe2\x82\"").ok());          // truncated sequence
  CHECK(parse_json("\"\xe2\x82\xac\"").ok());            // euro sign
}

TEST_CASE("json: json_quote output parses back to the same string") {
  const std::string s = std::string("a\"b\\c\n\x01\x1f") + "\xc3\xa9";
  auto r = parse_json(adapt3r::io::json_quote(s));
  REQUIRE(r.ok());
  CHECK(r.value().as_string() == s);
}
