// SPDX-License-Identifier: MIT
// Test helper: opens tests/data/geometry/geometry_fixture.safetensors
// (tools/fixtures/fixtures_geometry.py).
#pragma once

#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include <doctest/doctest.h>

#include "adapt3r/io/safetensors.hpp"

namespace adapt3r::test {

/// The fixture, opened once per test executable; REQUIREs that it opens.
inline const io::Safetensors& geometry_fixture() {
  static const io::Safetensors file = [] {
    auto r = io::Safetensors::open(std::string(ADAPT3R_TEST_DATA_DIR) +
                                   "/geometry/geometry_fixture.safetensors");
    if (!r) {
      MESSAGE(r.error().what());
      std::abort();  // a missing fixture is a broken checkout, not a test result
    }
    return std::move(r).value();
  }();
  return file;
}

/// Returns fixture tensor `name` converted to T (REQUIREs it exists and converts).
template <class T>
std::vector<T> fixture_tensor(const char* name) {
  const io::TensorInfo* t = geometry_fixture().find(name);
  REQUIRE_MESSAGE(t != nullptr, "fixture tensor missing: " << name);
  auto v = io::read_vector<T>(*t);
  REQUIRE_MESSAGE(v.ok(), name);
  return std::move(v).value();
}

/// Returns the raw binary16 bit patterns of F16 fixture tensor `name`.
inline std::vector<std::uint16_t> fixture_half_bits(const char* name) {
  const io::TensorInfo* t = geometry_fixture().find(name);
  REQUIRE_MESSAGE(t != nullptr, "fixture tensor missing: " << name);
  REQUIRE(t->dtype == io::DType::F16);
  std::vector<std::uint16_t> bits(t->numel);
  for (std::size_t i = 0; i < bits.size(); ++i)  // little-endian on disk
    bits[i] = static_cast<std::uint16_t>(std::to_integer<unsigned>(t->bytes[2 * i]) |
                                         (std::to_integer<unsigned>(t->bytes[2 * i + 1]) << 8));
  return bits;
}

/// True iff a and b have the same bit pattern (so +0 != -0, and NaN == NaN of the same payload).
inline bool same_bits(float a, float b) {
  std::uint32_t x, y;
  std::memcpy(&x, &a, 4);
  std::memcpy(&y, &b, 4);
  return x == y;
}

/// Returns the integer metadata value `key` (REQUIREs it exists).
inline long fixture_meta_int(const char* key) {
  const std::string* v = geometry_fixture().metadata_value(key);
  REQUIRE_MESSAGE(v != nullptr, "fixture metadata missing: " << key);
  return std::stol(*v);
}

}  // namespace adapt3r::test
