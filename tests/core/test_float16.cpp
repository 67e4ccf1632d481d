// SPDX-License-Identifier: MIT
// float16.hpp: binary16 and bfloat16 conversions are exact and round to nearest even.
#include <doctest/doctest.h>

#include <cmath>
#include <cstdint>
#include <vector>

#include "adapt3r/core/float16.hpp"
#include "adapt3r/io/safetensors.hpp"

namespace {

// Independent oracle: the value of a binary16 pattern from its definition.
double half_value(std::uint16_t h) {
  const double sign = (h >> 15) ? -1.0 : 1.0;
  const int exp = (h >> 10) & 0x1f;
  const int mant = h & 0x3ff;
  if (exp == 0) return sign * std::ldexp(mant, -24);
  if (exp == 31) return mant ? NAN : sign * HUGE_VAL;
  return sign * std::ldexp(1024 + mant, exp - 25);
}

}  // namespace

TEST_CASE("float16: every binary16 pattern converts to its exact value") {
  for (unsigned h = 0; h < 65536; ++h) {
    CAPTURE(h);
    const double expected = half_value(static_cast<std::uint16_t>(h));
    const float got = adapt3r::half_bits_to_float(static_cast<std::uint16_t>(h));
    if (std::isnan(expected)) {
      CHECK(std::isnan(got));
    } else {
      REQUIRE(static_cast<double>(got) == expected);
      CHECK(std::signbit(got) == ((h >> 15) != 0));
    }
  }
}

TEST_CASE("float16: every finite half round-trips, and midpoints round to the even neighbour") {
  int midpoints = 0;
  for (unsigned h = 0; h < 0x7c00; ++h) {  // positive finite halves; the sign is symmetric below
    const auto a = static_cast<std::uint16_t>(h);
    const float fa = adapt3r::half_bits_to_float(a);
    REQUIRE(adapt3r::float_to_half_bits(fa) == a);
    REQUIRE(adapt3r::float_to_half_bits(-fa) == (a | 0x8000u));
    const auto b = static_cast<std::uint16_t>(h + 1);  // next half up
    if (b == 0x7c00u) continue;  // the overflow boundary is checked against numpy below
    const double mid = (static_cast<double>(fa) + half_value(b)) / 2;
    const auto fm = static_cast<float>(mid);
    if (static_cast<double>(fm) != mid) continue;  // mid not representable in float: skip
    const std::uint16_t even = (a & 1u) ? b : a;
    CAPTURE(h);
    REQUIRE(adapt3r::float_to_half_bits(fm) == even);
    REQUIRE(adapt3r::float_to_half_bits(std::nextafter(fm, 0.0f)) == a);
    REQUIRE(adapt3r::float_to_half_bits(std::nextafter(fm, INFINITY)) == b);
    ++midpoints;
  }
  MESSAGE("midpoints checked: " << midpoints);
  CHECK(midpoints > 30000);
}

TEST_CASE("float16: float→F16 equals numpy and float→BF16 equals PyTorch on the committed cases") {
  auto file =
      adapt3r::io::Safetensors::open(ADAPT3R_TEST_DATA_DIR "/io/float_conversions.safetensors");
  REQUIRE_MESSAGE(file.ok(), (file.ok() ? "" : file.error().what()));
  const auto& st = file.value();
  auto f = adapt3r::io::read_vector<float>(*st.find("f32"));
  auto h = adapt3r::io::read_vector<std::uint16_t>(*st.find("f16_bits_numpy"));
  auto b = adapt3r::io::read_vector<std::uint16_t>(*st.find("bf16_bits_torch"));
  REQUIRE((f.ok() && h.ok() && b.ok()));
  const auto& fv = f.value();
  REQUIRE(fv.size() == h.value().size());
  REQUIRE(fv.size() == b.value().size());
  std::size_t f16_mismatch = 0, bf16_mismatch = 0;
  for (std::size_t i = 0; i < fv.size(); ++i) {
    f16_mismatch += adapt3r::float_to_half_bits(fv[i]) != h.value()[i];
    bf16_mismatch += adapt3r::float_to_bfloat16_bits(fv[i]) != b.value()[i];
  }
  MESSAGE("values compared: " << fv.size());
  CHECK(fv.size() > 8000);
  CHECK(f16_mismatch == 0);
  CHECK(bf16_mismatch == 0);
}

TEST_CASE("float16: NaN stays NaN through both formats") {
  const float qnan = std::nanf("");
  CHECK(std::isnan(adapt3r::round_to_half(qnan)));
  CHECK(std::isnan(adapt3r::bfloat16_bits_to_float(adapt3r::float_to_bfloat16_bits(qnan))));
  CHECK(std::isnan(adapt3r::round_to_half(-qnan)));
  CHECK(adapt3r::round_to_half(1e6f) == INFINITY);
  CHECK(adapt3r::round_to_half(-1e6f) == -INFINITY);
}
