// SPDX-License-Identifier: MIT
// The heads' forward passes and the aggregation allocate nothing: a counting global operator new
// (this TU replaces it for the whole executable) and Eigen's malloc check, on 1 and 2 threads.
#include <doctest/doctest.h>

#include <string>
#include <vector>

#include "adapt3r/compute/thread_pool.hpp"
#include "adapt3r/compute/workspace.hpp"
#include "adapt3r/heads/act.hpp"
#include "adapt3r/heads/baku.hpp"
#include "adapt3r/policy/temporal_aggregation.hpp"
#include "heads_test_support.hpp"
#include "nn/fixture.hpp"

#include "support/allocation_counter.hpp"

using namespace adapt3r;
using adapt3r::test::allocations_during;

namespace {
std::vector<int>* volatile g_sink = nullptr;

template <class Head, class Scalar>
void check_no_alloc(const char* rel) {
  const fixture::File f(rel);
  auto ws =
      heads_test::store(heads_test::recipe_tensors(std::string(rel)), f.meta("adapt3r.config"));
  auto head = Head::load(ws, heads_test::head_config(ws));
  REQUIRE(head.ok());
  const Head& h = head.value();
  const std::vector<Scalar> token(static_cast<std::size_t>(h.token_dim()), Scalar(0.25));
  const heads::HeadInputs<Scalar> in{token.data(), token.data(), token.data()};
  std::vector<Scalar> out(static_cast<std::size_t>(h.chunk_size() * h.action_dim()));
  ThreadPool pool(2);
  for (ThreadPool* p : {static_cast<ThreadPool*>(nullptr), &pool}) {
    auto w = Workspace::create(h.workspace_size(p ? p->threads() : 1).bytes());
    REQUIRE(w.ok());
    Status st = Status::invalid_argument;
    CHECK(allocations_during([&] { st = h.forward(in, out.data(), w.value().bytes(), p); }) == 0);
    CHECK(st == Status::ok);
  }
}
}  // namespace

TEST_CASE("the allocation counter sees a heap allocation (so a zero below means none happened)") {
  const long n = allocations_during([] {
    g_sink = new std::vector<int>(16);
    delete g_sink;
  });
  CHECK(n >= 2);
}

TEST_CASE_TEMPLATE("ActHead::forward at the paper size (chunk 10) allocates nothing", Scalar, float,
                   double) {
  check_no_alloc<heads::ActHead<Scalar>, Scalar>("heads/act_c10.safetensors");
}

TEST_CASE_TEMPLATE("BakuHead::forward at the paper size (chunk 15) allocates nothing", Scalar,
                   float, double) {
  check_no_alloc<heads::BakuHead<Scalar>, Scalar>("heads/baku_c15.safetensors");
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
