// SPDX-License-Identifier: MIT
// TemporalAggregator and ActionQueue reproduce the authors' _get_action_agg / _get_action_no_agg.
#include <doctest/doctest.h>

#include <cstdint>
#include <cstring>
#include <limits>
#include <string>
#include <vector>

#include "adapt3r/policy/temporal_aggregation.hpp"
#include "nn/fixture.hpp"

using namespace adapt3r;

namespace {
const char* kCases[] = {"heads/temporal_agg_c5.safetensors", "heads/temporal_agg_c16.safetensors",
                        "heads/temporal_agg_c4_long_horizon.safetensors"};
}

TEST_CASE_TEMPLATE(
    "the aggregator equals a numpy transcription of _get_action_agg bit for bit, resets included",
    Scalar, float, double) {
  for (const char* rel : kCases) {
    const fixture::File f(rel);
    const auto shape = f.shape("chunks");
    const auto steps = static_cast<std::ptrdiff_t>(shape[0]),
               C = static_cast<std::ptrdiff_t>(shape[1]), A = static_cast<std::ptrdiff_t>(shape[2]);
    const auto chunks = fixture::as<Scalar>(f.get<float>("chunks"));
    const auto expected = f.get<float>("agg");
    std::size_t n_reset = 0;
    const auto reset = f.get_bool("reset", n_reset);
    policy::TemporalAggregator<Scalar> agg(C, A);
    std::vector<Scalar> action(static_cast<std::size_t>(A));
    std::size_t bad = 0;
    for (std::ptrdiff_t t = 0; t < steps; ++t) {
      if (reset[static_cast<std::size_t>(t)]) agg.reset();
      REQUIRE(agg.step(chunks.data() + t * C * A, action.data()) == Status::ok);
      for (std::ptrdiff_t a = 0; a < A; ++a) {
        // The reference rounds its float64 mean to float32 once; so must a double aggregator.
        const float got = static_cast<float>(action[static_cast<std::size_t>(a)]);
        if (std::memcmp(&got, &expected[static_cast<std::size_t>(t * A + a)], sizeof(float)) != 0)
          ++bad;
      }
    }
    CHECK_MESSAGE(bad == 0, rel << ": " << bad << " values differ");
  }
}

TEST_CASE(
    "the aggregated action is the plain mean of the still-valid predictions (min(n, C) of them)") {
  const std::ptrdiff_t C = 4, A = 1;
  policy::TemporalAggregator<double> agg(C, A);
  for (int t = 0; t < 10; ++t) {
    double chunk[C];
    for (int i = 0; i < C; ++i) chunk[i] = 100.0 * t + i;  // P_t[i]
    double a = 0;
    REQUIRE(agg.step(chunk, &a) == Status::ok);
    const int m = t + 1 < C ? t + 1 : static_cast<int>(C);
    double mean = 0;
    for (int i = 0; i < m; ++i) mean += 100.0 * (t - i) + i;  // P_{t-i}[i]
    CHECK(a == doctest::Approx(mean / m).epsilon(1e-15));
    CHECK(agg.valid() == m);
  }
}

TEST_CASE("the aggregator reports an empty history and ignores a non-finite chunk") {
  policy::TemporalAggregator<float> agg(3, 2);
  float a[2] = {5, 5};
  CHECK(agg.current(a) == Status::invalid_argument);
  CHECK((a[0] == 0.0f && a[1] == 0.0f));
  const float c1[6] = {1, 2, 3, 4, 5, 6};
  REQUIRE(agg.push(c1) == Status::ok);
  float bad[6] = {1, 2, 3, 4, 5, 6};
  bad[4] = std::numeric_limits<float>::quiet_NaN();
  CHECK(agg.push(bad) == Status::non_finite_input);
  CHECK(agg.valid() == 1);
  REQUIRE(agg.current(a) == Status::ok);
  CHECK((a[0] == 1.0f && a[1] == 2.0f));
  agg.reset();
  CHECK(agg.valid() == 0);
}

TEST_CASE_TEMPLATE(
    "the action queue equals a transcription of _get_action_no_agg, including when it queries",
    Scalar, float, double) {
  for (const char* rel : kCases) {
    const fixture::File f(rel);
    const auto shape = f.shape("chunks");
    const auto steps = static_cast<std::ptrdiff_t>(shape[0]),
               C = static_cast<std::ptrdiff_t>(shape[1]), A = static_cast<std::ptrdiff_t>(shape[2]);
    const auto chunks = fixture::as<Scalar>(f.get<float>("chunks"));
    const auto expected = f.get<float>("queue");
    const auto horizon = static_cast<std::ptrdiff_t>(f.get<std::int64_t>("horizon")[0]);
    std::size_t n = 0;
    const auto reset = f.get_bool("reset", n);
    const auto queried = f.get_bool("queried", n);
    policy::ActionQueue<Scalar> q(horizon, A);
    std::vector<Scalar> action(static_cast<std::size_t>(A));
    std::size_t bad = 0;
    for (std::ptrdiff_t t = 0; t < steps; ++t) {
      const auto ts = static_cast<std::size_t>(t);
      if (reset[ts]) q.reset();
      CHECK(q.empty() == queried[ts]);
      if (q.empty()) REQUIRE(q.refill(chunks.data() + t * C * A, C) == Status::ok);
      REQUIRE(q.pop(action.data()) == Status::ok);
      for (std::ptrdiff_t a = 0; a < A; ++a)
        if (action[static_cast<std::size_t>(a)] !=
            static_cast<Scalar>(
                expected[ts * static_cast<std::size_t>(A) + static_cast<std::size_t>(a)]))
          ++bad;
    }
    CHECK_MESSAGE(bad == 0, rel);
  }
}

TEST_CASE("popping an empty queue gives invalid_argument and zeros") {
  policy::ActionQueue<float> q(2, 3);
  float a[3] = {1, 1, 1};
  CHECK(q.pop(a) == Status::invalid_argument);
  CHECK((a[0] == 0.0f && a[1] == 0.0f && a[2] == 0.0f));
}
