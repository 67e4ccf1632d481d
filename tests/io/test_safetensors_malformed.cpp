// SPDX-License-Identifier: MIT
// The malformed-file corpus: every kind of broken safetensors file is rejected with its error.
//
// With ADAPT3R_DUMP_CORPUS=<dir> set, the cases are also written there as files (the fuzzer's
// seed corpus in tests/fuzz/corpus/safetensors is made this way).
#include <doctest/doctest.h>

#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "adapt3r/io/safetensors.hpp"
#include "support/safetensors_bytes.hpp"

using adapt3r::ErrorCode;
using adapt3r::io::Safetensors;
using adapt3r::test::safetensors_bytes;

namespace {

struct Case {
  const char* name;
  std::vector<std::byte> bytes;
  ErrorCode expected;
  const char* message_part;  // a piece of the message that names what is wrong
};

std::string entry(const std::string& name, const std::string& dtype, const std::string& shape,
                  const std::string& offsets) {
  return "\"" + name + "\":{\"dtype\":\"" + dtype + "\",\"shape\":" + shape +
         ",\"data_offsets\":" + offsets + "}";
}

std::vector<Case> corpus() {
  const std::string a = entry("a", "F32", "[2]", "[0,8]");
  std::vector<Case> c;
  c.push_back({"shorter_than_length_field", std::vector<std::byte>(5, std::byte{0}),
               ErrorCode::header_too_small, "shorter"});
  c.push_back({"huge_header_length", safetensors_bytes("{}", 0, 100'000'001ull),
               ErrorCode::header_too_large, "100000001"});
  c.push_back({"header_length_2^64-1", safetensors_bytes("{}", 0, 0xffffffffffffffffull - 1),
               ErrorCode::header_too_large, "exceeds"});
  c.push_back({"header_past_end_of_file", safetensors_bytes("{" + a + "}", 8, 5000),
               ErrorCode::invalid_header_length, "5000"});
  c.push_back(
      {"header_length_zero", safetensors_bytes("", 0, 0), ErrorCode::header_too_small, "below 2"});
  c.push_back(
      {"not_utf8", safetensors_bytes("{\"\xff\":{}}", 0), ErrorCode::invalid_header, "UTF-8"});
  c.push_back({"not_json", safetensors_bytes("{\"a\":", 0), ErrorCode::invalid_header, "JSON"});
  c.push_back({"does_not_start_with_brace", safetensors_bytes("[1,2]   ", 0),
               ErrorCode::invalid_header_start, "'{'"});
  c.push_back({"nul_padding", safetensors_bytes(std::string("{}\0\0\0\0\0\0", 8), 0),
               ErrorCode::invalid_header, "JSON"});
  c.push_back({"duplicate_tensor_name",
               safetensors_bytes("{" + a + "," + entry("a", "F32", "[2]", "[8,16]") + "}", 16),
               ErrorCode::duplicate_key, "\"a\""});
  c.push_back({"duplicate_metadata_key",
               safetensors_bytes("{\"__metadata__\":{\"k\":\"1\",\"k\":\"2\"}}", 0),
               ErrorCode::duplicate_key, "\"k\""});
  c.push_back({"unknown_dtype", safetensors_bytes("{" + entry("a", "F31", "[2]", "[0,8]") + "}", 8),
               ErrorCode::unknown_dtype, "F31"});
  c.push_back({"negative_offset",
               safetensors_bytes("{" + entry("a", "F32", "[2]", "[-8,0]") + "}", 8),
               ErrorCode::invalid_header, "'a'"});
  c.push_back(
      {"offset_overflows_u64",
       safetensors_bytes("{" + entry("a", "F32", "[2]", "[0,18446744073709551616]") + "}", 8),
       ErrorCode::invalid_header, "'a'"});
  c.push_back({"fractional_offset",
               safetensors_bytes("{" + entry("a", "F32", "[2]", "[0,8.0]") + "}", 8),
               ErrorCode::invalid_header, "'a'"});
  c.push_back({"three_offsets",
               safetensors_bytes("{" + entry("a", "F32", "[2]", "[0,4,8]") + "}", 8),
               ErrorCode::invalid_header, "'a'"});
  c.push_back({"negative_dimension",
               safetensors_bytes("{" + entry("a", "F32", "[-2]", "[0,8]") + "}", 8),
               ErrorCode::invalid_header, "'a'"});
  c.push_back({"end_before_begin",
               safetensors_bytes("{" + entry("a", "F32", "[0]", "[0,0]") + "," +
                                     entry("b", "F32", "[2]", "[8,0]") + "}",
                                 8),
               ErrorCode::invalid_offset, "'b'"});
  c.push_back({"overlapping_offsets",
               safetensors_bytes("{" + a + "," + entry("b", "F32", "[2]", "[4,12]") + "}", 12),
               ErrorCode::invalid_offset, "overlap"});
  c.push_back({"aliased_tensors",
               safetensors_bytes("{" + a + "," + entry("b", "F32", "[2]", "[0,8]") + "}", 8),
               ErrorCode::invalid_offset, "overlap"});
  c.push_back({"gap_between_tensors",
               safetensors_bytes("{" + a + "," + entry("b", "F32", "[2]", "[12,20]") + "}", 20),
               ErrorCode::invalid_offset, "gap"});
  c.push_back({"first_tensor_not_at_zero",
               safetensors_bytes("{" + entry("a", "F32", "[2]", "[4,12]") + "}", 12),
               ErrorCode::invalid_offset, "gap"});
  c.push_back({"shape_does_not_match_offsets",
               safetensors_bytes("{" + entry("a", "F32", "[3]", "[0,8]") + "}", 8),
               ErrorCode::tensor_invalid_info, "needs 12 bytes"});
  c.push_back(
      {"element_count_overflows",
       safetensors_bytes("{" + entry("a", "F32", "[4294967296,4294967296]", "[0,8]") + "}", 8),
       ErrorCode::validation_overflow, "'a'"});
  c.push_back(
      {"bit_count_overflows",
       safetensors_bytes("{" + entry("a", "F64", "[4611686018427387904]", "[0,8]") + "}", 8),
       ErrorCode::validation_overflow, "'a'"});
  c.push_back({"sub_byte_dtype_odd_count",
               safetensors_bytes("{" + entry("a", "F4", "[3]", "[0,2]") + "}", 2),
               ErrorCode::misaligned_slice, "whole number of bytes"});
  c.push_back({"trailing_bytes", safetensors_bytes("{" + a + "}", 9),
               ErrorCode::metadata_incomplete_buffer, "trailing"});
  c.push_back({"truncated_data", safetensors_bytes("{" + a + "}", 6),
               ErrorCode::metadata_incomplete_buffer, "truncated"});
  c.push_back({"metadata_value_not_string", safetensors_bytes("{\"__metadata__\":{\"k\":1}}", 0),
               ErrorCode::invalid_header, "'k'"});
  c.push_back({"metadata_not_object", safetensors_bytes("{\"__metadata__\":[]}", 0),
               ErrorCode::invalid_header, "__metadata__"});
  c.push_back(
      {"entry_not_object", safetensors_bytes("{\"a\":5}", 0), ErrorCode::invalid_header, "'a'"});
  c.push_back({"missing_dtype",
               safetensors_bytes("{\"a\":{\"shape\":[],\"data_offsets\":[0,4]}}", 4),
               ErrorCode::invalid_header, "dtype"});
  c.push_back(
      {"deeply_nested",
       safetensors_bytes("{\"a\":" + std::string(200, '[') + std::string(200, ']') + "}", 0),
       ErrorCode::invalid_header, "nesting"});
  return c;
}

void maybe_dump(const Case& k) {
  const char* dir = std::getenv("ADAPT3R_DUMP_CORPUS");
  if (!dir) return;
  const std::string path = std::string(dir) + "/" + k.name + ".safetensors";
  if (std::FILE* f = std::fopen(path.c_str(), "wb")) {
    std::fwrite(k.bytes.data(), 1, k.bytes.size(), f);
    std::fclose(f);
  }
}

}  // namespace

TEST_CASE("safetensors: every malformed file is rejected with its specific error") {
  const auto cases = corpus();
  for (const Case& k : cases) {
    CAPTURE(k.name);
    maybe_dump(k);
    auto r = Safetensors::parse(adapt3r::Span<const std::byte>(k.bytes.data(), k.bytes.size()));
    REQUIRE_FALSE(r.ok());
    CHECK_MESSAGE(r.error().code == k.expected, r.error().what());
    CHECK_MESSAGE(r.error().message.find(k.message_part) != std::string::npos, r.error().what());
  }
  MESSAGE("malformed cases: " << cases.size());
}

TEST_CASE("safetensors: JSON whitespace around the header is accepted, as the Rust reader does") {
  const std::string a = entry("a", "F32", "[2]", "[0,8]");
  for (const std::string& h : {"  {" + a + "}", "\n\t{" + a + "}  \n", "{" + a + "}       "}) {
    const auto bytes = safetensors_bytes(h, 8);
    auto r = Safetensors::parse(adapt3r::Span<const std::byte>(bytes.data(), bytes.size()));
    REQUIRE_MESSAGE(r.ok(), (r.ok() ? "" : r.error().what()));
    CHECK(r.value().tensors().size() == 1);
  }
}

TEST_CASE("safetensors: empty and zero-size files are valid where the format allows") {
  for (const std::string& h : {std::string("{}"), std::string("{\"__metadata__\":null}"),
                               "{" + entry("z", "F32", "[0,5]", "[0,0]") + "}"}) {
    const auto bytes = safetensors_bytes(h, 0);
    auto r = Safetensors::parse(adapt3r::Span<const std::byte>(bytes.data(), bytes.size()));
    REQUIRE_MESSAGE(r.ok(), (r.ok() ? "" : r.error().what()));
  }
}

TEST_CASE("safetensors: a missing file is an io_error naming the path") {
  auto r = Safetensors::open("/nonexistent/dir/model.safetensors");
  REQUIRE_FALSE(r.ok());
  CHECK(r.error().code == ErrorCode::io_error);
  CHECK(r.error().message.find("/nonexistent/dir/model.safetensors") != std::string::npos);
}
