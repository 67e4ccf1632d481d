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

// Loaders written with the propagation macros: each step's error comes back unchanged, and later
// steps do not run.
int g_steps = 0;
Result<int> sum_of_positives(int a, int b) {
  ADAPT3R_TRY(const int x, parse_positive(a));
  ++g_steps;
  int y = 0;
  ADAPT3R_TRY(y, parse_positive(b));
  ++g_steps;
  return x + y;
}
adapt3r::VoidResult check_positive(int v) {
  ADAPT3R_RETURN_IF_ERROR(parse_positive(v));
  ++g_steps;
  return adapt3r::Ok{};
}
Result<std::unique_ptr<int>> boxed(int v) {
  ADAPT3R_TRY(auto x, parse_positive(v));
  return std::make_unique<int>(x);
}
Result<int> unbox(int v) {
  ADAPT3R_TRY(std::unique_ptr<int> p, boxed(v));  // move-only values move out of the Result
  return *p;
}
}  // namespace

TEST_CASE("ADAPT3R_TRY declares or assigns the value, or returns the error before the next step") {
  g_steps = 0;
  CHECK(sum_of_positives(2, 3).value() == 5);
  CHECK(g_steps == 2);
  g_steps = 0;
  auto first = sum_of_positives(-1, 3);
  REQUIRE_FALSE(first.ok());
  CHECK(first.error().message == "value -1 is not positive");
  CHECK(g_steps == 0);
  auto second = sum_of_positives(1, 0);
  REQUIRE_FALSE(second.ok());
  CHECK(second.error().message == "value 0 is not positive");
  CHECK(g_steps == 1);
  CHECK(unbox(4).value() == 4);
  CHECK(unbox(-4).error().code == ErrorCode::invalid_argument);
}

TEST_CASE("ADAPT3R_RETURN_IF_ERROR passes an ok result by and returns an error as it is") {
  g_steps = 0;
  CHECK(check_positive(1).ok());
  CHECK(g_steps == 1);
  auto bad = check_positive(-7);
  REQUIRE_FALSE(bad.ok());
  CHECK(bad.error().what() == "invalid_argument: value -7 is not positive");
  CHECK(g_steps == 1);
}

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
