// SPDX-License-Identifier: MIT
// Policy::act at the paper's sizes (ACT chunk 10, BAKU chunk 15, Diffusion Policy chunk 8 with
// down_dims 256/512/1024) allocates nothing and throws nothing after warm-up, on 1 and 2 threads.
// This TU replaces the global operator new for the whole executable.
#include <doctest/doctest.h>

#include <vector>

#include "policy_test_support.hpp"
#include "support/allocation_counter.hpp"

using namespace adapt3r;
using adapt3r::test::allocations_during;

TEST_CASE("Policy::act allocates nothing in steady state for every head at paper size") {
  const auto obs = policy_test::sample_observation();
  for (const char* head : {"act", "baku", "diffusion_policy"}) {
    CAPTURE(head);
    const auto p = policy_test::demo_policy<float>(policy_test::edited_config(head));
    for (int threads : {1, 2}) {
      CAPTURE(threads);
      auto w = p.make_workspace(threads);
      REQUIRE(w.ok());
      std::vector<float> action(static_cast<std::size_t>(p.action_dim()));
      Status s = p.act(obs.view, w.value(), Span<float>(action.data(), action.size()));  // warm-up
      REQUIRE(s == Status::ok);
      bool threw = false;
      const int steps = std::string(head) == "diffusion_policy" ? 3 : 12;
      const long n = allocations_during([&] {
        try {
          for (int i = 0; i < steps; ++i)
            s = p.act(obs.view, w.value(), Span<float>(action.data(), action.size()));
          p.reset(w.value());
          s = p.act(obs.view, w.value(), Span<float>(action.data(), action.size()));
        } catch (...) {
          threw = true;
        }
      });
      CHECK(n == 0);
      CHECK_FALSE(threw);
      CHECK(s == Status::ok);
    }
  }
}

TEST_CASE("Adapt3REncoder::encode allocates nothing, with inspection on, on 1 and 2 threads") {
  const auto obs = policy_test::sample_observation();
  const auto p = policy_test::demo_policy<float>(policy_test::edited_config("act"));
  for (int threads : {1, 2}) {
    CAPTURE(threads);
    auto w = p.encoder().make_workspace(threads);
    REQUIRE(w.ok());
    w.value().record_attention = true;
    w.value().time_stages = true;
    REQUIRE(p.encoder().encode(obs.view, w.value()) == Status::ok);
    Status s = Status::invalid_argument;
    const long n = allocations_during([&] {
      for (int i = 0; i < 3; ++i) s = p.encoder().encode(obs.view, w.value());
    });
    CHECK(n == 0);
    CHECK(s == Status::ok);
  }
}

TEST_CASE("the aggregator and the action queue allocate nothing after construction") {
  policy::TemporalAggregator<float> agg(16, 7);
  policy::ActionQueue<float> q(8, 7);
  std::vector<float> chunk(16 * 7, 0.5f), a(7);
  const long n = allocations_during([&] {
    for (int t = 0; t < 40; ++t) {
      if (t == 20) agg.reset();
      (void)agg.step(chunk.data(), a.data());
      if (q.empty()) (void)q.refill(chunk.data(), 16);
      (void)q.pop(a.data());
    }
  });
  CHECK(n == 0);
}
