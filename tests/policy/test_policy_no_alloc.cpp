// SPDX-License-Identifier: MIT
// Policy::act at the paper's sizes (ACT chunk 10, BAKU chunk 15, Diffusion Policy chunk 8 with
// down_dims 256/512/1024) allocates nothing and throws nothing after warm-up, on 1 and 2 threads;
// the workspace is one block of the size query's bytes, the caller's own if it wants.
// This TU replaces the global operator new for the whole executable.
#include <doctest/doctest.h>

#include <cstring>
#include <string>
#include <vector>

#include "policy_test_support.hpp"
#include "support/allocation_counter.hpp"

using namespace adapt3r;
using adapt3r::test::allocations_during;

TEST_CASE(
    "Policy::act allocates nothing in steady state for every head at paper size, and with "
    "absolute 6-D actions in the hand frame (eecf) converted to axis-angle") {
  const auto obs = policy_test::sample_observation();
  // T_world_hand for the eecf configuration: the hand 0.2 m above the origin, pointing down.
  const float hand_mat[16] = {1, 0, 0, 0, 0, -1, 0, 0, 0, 0, -1, 0.2f, 0, 0, 0, 1};
  Observation with_hand = obs.view;
  with_hand.hand_mat = Span<const float>(hand_mat, 16);
  for (const char* head : {"act", "baku", "diffusion_policy", "act abs_rot6d eecf"}) {
    CAPTURE(head);
    const bool abs = std::string(head) == "act abs_rot6d eecf";
    std::string config = abs ? policy_test::abs_config("act") : policy_test::edited_config(head);
    if (abs)
      policy_test::replace_once(config, "\"temporal_agg\"", "\"eecf\": true, \"temporal_agg\"");
    const auto p = policy_test::demo_policy<float>(config);
    const Observation& view = abs ? with_hand : obs.view;
    for (int threads : {1, 2}) {
      CAPTURE(threads);
      auto w = p.make_workspace(threads);
      REQUIRE(w.ok());
      std::vector<float> action(static_cast<std::size_t>(p.output_dim()));
      Status s = p.act(view, w.value(), Span<float>(action.data(), action.size()));  // warm-up
      REQUIRE(s == Status::ok);
      bool threw = false;
      const int steps = std::string(head) == "diffusion_policy" ? 3 : 12;
      const long n = allocations_during([&] {
        try {
          for (int i = 0; i < steps; ++i)
            s = p.act(view, w.value(), Span<float>(action.data(), action.size()));
          p.reset(w.value());
          s = p.act(view, w.value(), Span<float>(action.data(), action.size()));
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

namespace {

// The demo model of `head` as a model file's bytes in memory (what a controller links into its
// binary or reads from flash at start-up).
std::vector<std::byte> demo_model_bytes(const std::string& head) {
  auto bytes = model::demo_model_bytes(policy_test::edited_config(head), 1,
                                       [](model::WeightStore& ws) -> VoidResult {
                                         ADAPT3R_RETURN_IF_ERROR(policy::Policy<float>::load(ws));
                                         return Ok{};
                                       });
  REQUIRE_MESSAGE(bytes.ok(), (bytes.ok() ? "" : bytes.error().what()));
  return std::move(bytes).value();
}

// A caller's 64-byte-aligned block of at least `n` bytes (its own allocation, made before the
// allocations are counted).
Workspace caller_block(std::size_t n) {
  auto block = Workspace::create(n);
  REQUIRE(block.ok());
  return std::move(block).value();
}

}  // namespace

TEST_CASE(
    "a static memory pool: load from bytes, one size query, the caller's block; the heap is "
    "untouched after start-up") {
  const auto obs = policy_test::sample_observation();
  for (const char* head : {"act", "baku", "diffusion_policy"}) {
    CAPTURE(head);
    // Start-up: the model bytes, the load (the weights are copied into the policy) and the pool.
    const std::vector<std::byte> bytes = demo_model_bytes(head);
    auto loaded = policy::Policy<float>::load_from_memory(Span<const std::byte>(bytes));
    REQUIRE_MESSAGE(loaded.ok(), (loaded.ok() ? "" : loaded.error().what()));
    const policy::Policy<float>& p = loaded.value();
    const std::size_t need = p.workspace_size(1).bytes();
    Workspace pool = caller_block(need);
    std::fill(pool.memory().begin(), pool.memory().end(), std::byte{0xA5});  // it may hold anything

    std::vector<float> action(static_cast<std::size_t>(p.action_dim())), reference(action.size());
    Status s = Status::invalid_argument;
    bool made = false;
    const long n = allocations_during([&] {
      auto w = p.make_workspace(pool.memory(), 1);
      made = w.ok();
      if (!made) return;
      for (int i = 0; i < 3; ++i) s = p.act(obs.view, w.value(), Span<float>(action));
      CHECK(w.value().memory_bytes() == need);
      CHECK_FALSE(w.value().owns_memory());
    });
    REQUIRE(made);
    CHECK(n == 0);  // not even make_workspace allocates
    CHECK(s == Status::ok);

    // The same three steps in a workspace the policy allocates give the same bits.
    auto owned = p.make_workspace(1);
    REQUIRE(owned.ok());
    CHECK(owned.value().owns_memory());
    for (int i = 0; i < 3; ++i)
      REQUIRE(p.act(obs.view, owned.value(), Span<float>(reference)) == Status::ok);
    CHECK(std::memcmp(action.data(), reference.data(), action.size() * sizeof(float)) == 0);
  }
}

TEST_CASE("memory_bytes() is the size query, and an owned workspace is one allocation of it") {
  for (const char* head : {"act", "baku", "diffusion_policy"}) {
    CAPTURE(head);
    const auto p = policy_test::demo_policy<float>(policy_test::edited_config(head));
    const std::size_t need = p.workspace_size(1).bytes();
    const long calls = adapt3r::test::allocation_count();
    const std::size_t before = adapt3r::test::allocated_bytes();
    auto w = p.make_workspace(1);
    const long made_calls = adapt3r::test::allocation_count() - calls;
    const std::size_t made_bytes = adapt3r::test::allocated_bytes() - before;
    REQUIRE(w.ok());
    CHECK(made_calls == 1);
    CHECK(made_bytes == need);
    CHECK(w.value().memory_bytes() == need);
    for (int threads : {2, 3}) {
      CAPTURE(threads);
      auto wt = p.make_workspace(threads);
      REQUIRE(wt.ok());
      CHECK(wt.value().memory_bytes() == p.workspace_size(threads).bytes());
    }
    auto e = p.encoder().make_workspace(1);
    REQUIRE(e.ok());
    CHECK(e.value().memory_bytes() == p.encoder().workspace_size(1).bytes());
    CHECK(e.value().memory_bytes() < need);  // the policy's block holds the encoder's and more
  }
}

TEST_CASE(
    "make_workspace reports a block that is too small or misaligned, and a refused "
    "allocation, as errors") {
  const auto p = policy_test::demo_policy<float>(policy_test::edited_config("act"));
  const std::size_t need = p.workspace_size(1).bytes();
  Workspace block = caller_block(need + workspace_alignment);
  auto small = p.make_workspace(block.memory().subspan(0, need - 1), 1);
  REQUIRE_FALSE(small.ok());
  CHECK(small.error().code == ErrorCode::invalid_argument);
  CHECK(small.error().message.find(std::to_string(need - 1)) != std::string::npos);
  CHECK(small.error().message.find(std::to_string(need)) != std::string::npos);
  auto odd = p.make_workspace(block.memory().subspan(8, need), 1);
  REQUIRE_FALSE(odd.ok());
  CHECK(odd.error().message.find("aligned") != std::string::npos);

  bool threw = false;
  for (int threads : {1, 2}) {
    CAPTURE(threads);
    adapt3r::test::refuse_next_allocations(1);  // the block (1 thread) or the pool (2)
    try {
      auto refused = p.make_workspace(threads);
      adapt3r::test::refuse_next_allocations(0);
      REQUIRE_FALSE(refused.ok());
      CHECK(refused.error().message.find("cannot allocate") != std::string::npos);
    } catch (...) {
      threw = true;
    }
    adapt3r::test::refuse_next_allocations(0);
  }
  CHECK_FALSE(threw);
}
