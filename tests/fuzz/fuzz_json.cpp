// SPDX-License-Identifier: MIT
// libFuzzer target: the bounded JSON parser (used for headers and model metadata) on any bytes.
// Invariant: every string the parser returns is valid UTF-8 and survives json_quote → parse.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string_view>

#include "adapt3r/io/json.hpp"

namespace {
void check_strings(const adapt3r::io::JsonValue& v) {
  using adapt3r::io::JsonValue;
  if (v.is_string()) {
    if (!adapt3r::io::is_valid_utf8(v.as_string())) std::abort();
    auto again = adapt3r::io::parse_json(adapt3r::io::json_quote(v.as_string()));
    if (!again || again.value().as_string() != v.as_string()) std::abort();
  }
  for (const auto& k : v.keys())
    if (!adapt3r::io::is_valid_utf8(k)) std::abort();
  for (const JsonValue& c : v.values()) check_strings(c);
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  auto r = adapt3r::io::parse_json(text);
  if (r) check_strings(r.value());
  return 0;
}
