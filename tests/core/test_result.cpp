// SPDX-License-Identifier: MIT
// result.hpp and status.hpp: the error model's value types.
#include <doctest/doctest.h>

#include <memory>
#include <string>

#include "adapt3r/core/result.hpp"
#include "adapt3r/core/status.hpp"

using adapt3r::ErrorCode;
using adapt3r::Result;

namespace {
Result<int> parse_positive(int v) {
  if (v <= 0)
    return adapt3r::make_error(ErrorCode::invalid_argument,
                               "value " + std::to_string(v) + " is not positive");
  return v;
}
}  // namespace

TEST_CASE("Result holds either a value or an error naming what is wrong") {
  auto good = parse_positive(3);
  REQUIRE(good.ok());
  CHECK(good.value() == 3);
  auto bad = parse_positive(-2);
  REQUIRE_FALSE(bad.ok());
  CHECK(bad.error().code == ErrorCode::invalid_argument);
  CHECK(bad.error().what() == "invalid_argument: value -2 is not positive");
}

TEST_CASE("Result carries move-only values") {
  Result<std::unique_ptr<int>> r(std::make_unique<int>(7));
  REQUIRE(r.ok());
  std::unique_ptr<int> p = std::move(r).value();
  CHECK(*p == 7);
}

TEST_CASE(
    "value_or_throw throws adapt3r::Exception with the error, and returns the value otherwise") {
  CHECK(parse_positive(5).value_or_throw() == 5);
  try {
    (void)parse_positive(0).value_or_throw();
    FAIL("expected an exception");
  } catch (const adapt3r::Exception& e) {
    CHECK(e.code() == ErrorCode::invalid_argument);
    CHECK(std::string(e.what()) == "invalid_argument: value 0 is not positive");
  }
}

TEST_CASE("every Status and ErrorCode has a distinct name") {
  using adapt3r::Status;
  CHECK(std::string(adapt3r::to_string(Status::ok)) == "ok");
  CHECK(std::string(adapt3r::to_string(Status::all_points_masked)) == "all_points_masked");
  for (int a = 0; a <= static_cast<int>(ErrorCode::invalid_argument); ++a)
    for (int b = a + 1; b <= static_cast<int>(ErrorCode::invalid_argument); ++b)
      CHECK(std::string(adapt3r::to_string(static_cast<ErrorCode>(a))) !=
            adapt3r::to_string(static_cast<ErrorCode>(b)));
}
