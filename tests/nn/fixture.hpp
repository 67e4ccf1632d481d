// SPDX-License-Identifier: MIT
// Test support: reads a PyTorch fixture (tests/data/...) and compares outputs against it.
#pragma once

#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <memory>
#include <string>
#include <type_traits>
#include <vector>

#include "adapt3r/io/safetensors.hpp"

namespace fixture {

/// A fixture file; every accessor fails the current test (REQUIRE) if a tensor is missing.
class File {
 public:
  explicit File(const std::string& rel) : file_(open(rel)) {}

  template <class T>
  std::vector<T> get(const std::string& name) const {
    const auto* t = file_.find(name);
    if (!t) FAIL("fixture tensor missing: " << name);
    auto v = adapt3r::io::read_vector<T>(*t);
    if (!v) FAIL(v.error().what());
    return std::move(v).value();
  }

  /// Boolean tensors as a plain array of bool (std::vector<bool> has no data()).
  std::unique_ptr<bool[]> get_bool(const std::string& name, std::size_t& n) const {
    const auto bytes = get<std::uint8_t>(name);
    n = bytes.size();
    std::unique_ptr<bool[]> out(new bool[n]);
    for (std::size_t i = 0; i < n; ++i) out[i] = bytes[i] != 0;
    return out;
  }

  std::vector<std::uint64_t> shape(const std::string& name) const {
    const auto* t = file_.find(name);
    if (!t) FAIL("fixture tensor missing: " << name);
    return t->shape;
  }

  bool has(const std::string& name) const { return file_.find(name) != nullptr; }

  std::string meta(const std::string& key) const {
    const auto* v = file_.metadata_value(key);
    if (!v) FAIL("fixture metadata missing: " << key);
    return *v;
  }

 private:
  static adapt3r::io::Safetensors open(const std::string& rel) {
    auto f = adapt3r::io::Safetensors::open(std::string(ADAPT3R_TEST_DATA_DIR) + "/" + rel);
    REQUIRE_MESSAGE(f.ok(),
                    "cannot open fixture " << rel << ": " << (f.ok() ? "" : f.error().what()));
    return std::move(f).value();
  }
  adapt3r::io::Safetensors file_;
};

/// Name of the reference output for Scalar: `y` (float32 run) or `y_f64` (float64 run).
template <class Scalar>
std::string out_name(const std::string& base) {
  return std::is_same_v<Scalar, float> ? base : base + "_f64";
}

/// Relative tolerance (to the output's max abs value) against PyTorch: float32 1e-5 (issue 5's
/// bar), float64 1e-12 (a float64 reference is exact to ~1e-16; summation order costs the rest).
template <class Scalar>
constexpr double rel_tol() {
  return std::is_same_v<Scalar, float> ? 1e-5 : 1e-12;
}

/// Checks max|got - expected| <= rel_tol · max|expected| and reports both numbers.
template <class Scalar, class Ref>
void check_close(const std::string& what, const Scalar* got, const std::vector<Ref>& expected,
                 double tol = rel_tol<Scalar>()) {
  double err = 0, scale = 0;
  for (std::size_t i = 0; i < expected.size(); ++i) {
    const double e = static_cast<double>(expected[i]);
    const double g = static_cast<double>(got[i]);
    err = std::max(err, std::isfinite(g) ? std::fabs(g - e) : INFINITY);
    scale = std::max(scale, std::fabs(e));
  }
  MESSAGE(what << " [" << (std::is_same_v<Scalar, float> ? "f32" : "f64") << "]: max abs err "
               << err << ", scale " << scale << ", rel " << (scale > 0 ? err / scale : err));
  CHECK(err <= tol * std::max(scale, 1e-30));
}

/// Checks got == expected bit for bit (same values and signs of zero).
template <class Scalar, class Ref>
void check_exact(const std::string& what, const Scalar* got, const std::vector<Ref>& expected) {
  std::size_t bad = 0;
  for (std::size_t i = 0; i < expected.size(); ++i) {
    const Scalar e = static_cast<Scalar>(expected[i]);
    if (std::memcmp(&e, got + i, sizeof(Scalar)) != 0) ++bad;
  }
  MESSAGE(what << " [" << (std::is_same_v<Scalar, float> ? "f32" : "f64") << "]: " << bad << " of "
               << expected.size() << " values differ bitwise");
  CHECK(bad == 0);
}

/// Converts a float32 vector to Scalar (exact for double).
template <class Scalar>
std::vector<Scalar> as(const std::vector<float>& v) {
  return std::vector<Scalar>(v.begin(), v.end());
}

}  // namespace fixture
