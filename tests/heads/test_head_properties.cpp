// SPDX-License-Identifier: MIT
// One property suite for every action head (ACT, BAKU, Diffusion Policy), float and double: what
// the shared head interface (heads/head_inputs.hpp) promises, checked the same way for each.
//   * forward allocates nothing (a counting global operator new: tests/support, replaced for this
//     whole executable) and gives the same bits on 1, 2 and 3 threads;
//   * a NaN or inf in any input gives non_finite_input and all-zero actions;
//   * a null input or a workspace one byte short of workspace_size gives invalid_argument and zeros;
//   * a missing or misshaped tensor is a load error naming it with the expected (and actual) shape.
// Paper-size models where the fixtures have them (GEMM blocking changes with size), the small
// fixtures for the load errors and for DP in double.
#include <doctest/doctest.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <string>
#include <vector>

#include "adapt3r/compute/thread_pool.hpp"
#include "adapt3r/compute/workspace.hpp"
#include "adapt3r/core/finite.hpp"
#include "adapt3r/heads/act.hpp"
#include "adapt3r/heads/baku.hpp"
#include "adapt3r/heads/diffusion_policy.hpp"
#include "adapt3r/policy/noise.hpp"
#include "diffusion_test_support.hpp"
#include "heads_test_support.hpp"
#include "nn/fixture.hpp"
#include "support/allocation_counter.hpp"  // replaces operator new/delete for this executable
#include "support/reduced.hpp"

using namespace adapt3r;
using adapt3r::test::allocations_during;
using heads_test::Tensor;

namespace {

using heads_test::all_zero;
using heads_test::contains;
using heads_test::SmallModel;

template <class Head>
Head load_from(model::WeightStore& ws, const model::ConfigReader& head) {
  auto h = Head::load(ws, head);
  REQUIRE_MESSAGE(h.ok(), (h.ok() ? "" : h.error().what()));
  return std::move(h).value();
}

// The recipe-built paper-size ACT and BAKU of tests/data/heads (weights regenerated in C++).
template <class Head>
Head load_recipe(const char* rel) {
  const fixture::File f(rel);
  auto ws = heads_test::store(heads_test::recipe_tensors(rel), f.meta("adapt3r.config"));
  return load_from<Head>(ws, heads_test::head_config(ws));
}

// A small fixture head of tests/data (what every case runs at reduced sizes, support/reduced.hpp).
template <class Head>
Head load_small(const char* rel) {
  const SmallModel m(rel);
  auto ws = heads_test::store(m.tensors, m.config);
  return load_from<Head>(ws, heads_test::head_config(ws));
}

// What each head's case supplies: how to load it, and one tensor for the load-error claims.
struct TensorClaim {
  const char* name;
  const char* expected_shape;  // as WeightStore prints it
};

template <class S>
struct ActCase {
  using Scalar = S;
  using Head = heads::ActHead<S>;
  static constexpr const char* kSmall = "heads/act_small.safetensors";
  static constexpr TensorClaim kTensor{"act_model.transformer.encoder.layers.1.linear2.weight",
                                       "[32, 48]"};
  static Head load() {
    return test::kReduced ? load_small<Head>(kSmall)
                          : load_recipe<Head>("heads/act_c10.safetensors");
  }
};

template <class S>
struct BakuCase {
  using Scalar = S;
  using Head = heads::BakuHead<S>;
  static constexpr const char* kSmall = "heads/baku_small.safetensors";
  static constexpr TensorClaim kTensor{"trunk._policy.transformer.h.1.mlp.c_fc.weight",
                                       "[128, 32]"};
  static Head load() {
    return test::kReduced ? load_small<Head>(kSmall)
                          : load_recipe<Head>("heads/baku_c15.safetensors");
  }
};

template <class S>
struct DiffusionCase {
  using Scalar = S;
  using Head = heads::DiffusionPolicyHead<S>;
  static constexpr const char* kSmall = "diffusion/dp_small.safetensors";
  static constexpr TensorClaim kTensor{
      "networks.diffusion_model.net.up_modules.1.0.cond_encoder.1.weight", "[64, 192]"};
  // float: the paper-size UNet (down_dims 256/512/1024, lattice weights); double (and float at
  // reduced sizes): the small one.
  static Head load() {
    if constexpr (std::is_same_v<S, float> && !test::kReduced) {
      std::vector<std::byte> storage;
      std::string head;
      auto ws = dptest::paper_store(storage, head);
      const dptest::Json j(head);
      return load_from<Head>(ws, j.reader());
    } else {
      return load_small<Head>(kSmall);
    }
  }
};

/// Each case's head, loaded once for the whole executable (the paper-size DP takes seconds to load).
template <class C>
const typename C::Head& shared() {
  static const typename C::Head head = C::load();
  return head;
}

/// Deterministic inputs of the head's widths, values in [-1, 1], and standard-normal noise.
template <class Scalar>
struct Inputs {
  std::vector<Scalar> perception, lowdim, task, noise;
  template <class Head>
  explicit Inputs(const Head& h)
      : perception(fill(h.perception_dim(), 1)),
        lowdim(fill(h.lowdim_dim(), 2)),
        task(fill(h.task_dim(), 3)),
        noise(static_cast<std::size_t>(h.chunk_size() * h.action_dim())) {
    std::vector<float> n(noise.size());
    policy::NormalNoise(7).fill(Span<float>(n.data(), n.size()));
    for (std::size_t i = 0; i < n.size(); ++i) noise[i] = static_cast<Scalar>(n[i]);
  }
  static std::vector<Scalar> fill(std::ptrdiff_t n, unsigned seed) {
    std::vector<Scalar> v(static_cast<std::size_t>(n));
    for (std::size_t i = 0; i < v.size(); ++i)
      v[i] = static_cast<Scalar>(std::sin(0.37 * static_cast<double>(i * seed + 1)));
    return v;
  }
  [[nodiscard]] heads::HeadInputs<Scalar> view() const {
    return {perception.data(), lowdim.data(), task.data(),
            Span<const Scalar>(noise.data(), noise.size())};
  }
};

/// forward with a fresh output (filled with 7s, so zeros are written, not left) on `threads`.
template <class Head, class Scalar>
Status run(const Head& h, const heads::HeadInputs<Scalar>& in, std::vector<Scalar>& out,
           Span<std::byte> workspace, ThreadPool* pool) {
  out.assign(static_cast<std::size_t>(h.chunk_size() * h.action_dim()), Scalar(7));
  return h.forward(in, out.data(), workspace, pool);
}

}  // namespace

#define ADAPT3R_HEAD_CASES                                                                  \
  ActCase<float>, ActCase<double>, BakuCase<float>, BakuCase<double>, DiffusionCase<float>, \
      DiffusionCase<double>

TEST_CASE("the allocation counter sees a heap allocation (so a zero below means none happened)") {
  std::vector<int>* volatile p = nullptr;
  const long n = allocations_during([&] {
    p = new std::vector<int>(16);
    delete p;
  });
  CHECK(n >= 2);
}

TEST_CASE_TEMPLATE(
    "a head's forward allocates nothing and gives the same bits on 1, 2 and 3 threads", C,
    ADAPT3R_HEAD_CASES) {
  using Scalar = typename C::Scalar;
  const auto& h = shared<C>();
  CHECK(h.flops() > 0);
  const Inputs<Scalar> in(h);
  std::vector<Scalar> first, out;
  for (int threads : {1, 2, 3}) {
    CAPTURE(threads);
    ThreadPool pool(threads);
    ThreadPool* p = threads == 1 ? nullptr : &pool;
    auto w = Workspace::create(h.workspace_size(threads).bytes());
    REQUIRE(w.ok());
    out.assign(static_cast<std::size_t>(h.chunk_size() * h.action_dim()), Scalar(7));
    Status s = Status::invalid_argument;
    const long allocs =
        allocations_during([&] { s = h.forward(in.view(), out.data(), w.value().memory(), p); });
    CHECK(s == Status::ok);
    CHECK_MESSAGE(allocs == 0, allocs << " allocations");
    REQUIRE(adapt3r::all_finite(out.data(), out.size()));
    if (first.empty()) {
      first = out;
    } else {
      CHECK(std::memcmp(first.data(), out.data(), out.size() * sizeof(Scalar)) == 0);
    }
  }
}

TEST_CASE_TEMPLATE("a NaN or inf in any input gives non_finite_input and all-zero actions", C,
                   ADAPT3R_HEAD_CASES) {
  using Scalar = typename C::Scalar;
  const auto& h = shared<C>();
  auto w = Workspace::create(h.workspace_size(1).bytes());
  REQUIRE(w.ok());
  const Inputs<Scalar> good(h);
  // The noise is an input of DP only (the other heads ignore it).
  const int fields = std::is_same_v<typename C::Head, heads::DiffusionPolicyHead<Scalar>> ? 4 : 3;
  std::vector<Scalar> out;
  for (int field = 0; field < fields; ++field) {
    for (Scalar bad :
         {std::numeric_limits<Scalar>::quiet_NaN(), std::numeric_limits<Scalar>::infinity()}) {
      CAPTURE(field);
      Inputs<Scalar> in = good;
      std::vector<Scalar>& v = field == 0   ? in.perception
                               : field == 1 ? in.lowdim
                               : field == 2 ? in.task
                                            : in.noise;
      v[v.size() / 2] = bad;
      CHECK(run(h, in.view(), out, w.value().memory(), nullptr) == Status::non_finite_input);
      CHECK(all_zero(out));
    }
  }
}

TEST_CASE_TEMPLATE("a null input or an undersized workspace gives invalid_argument and zeros", C,
                   ADAPT3R_HEAD_CASES) {
  using Scalar = typename C::Scalar;
  const auto& h = shared<C>();
  const Inputs<Scalar> in(h);
  std::vector<Scalar> out;
  ThreadPool pool(2);
  for (ThreadPool* p : {static_cast<ThreadPool*>(nullptr), &pool}) {
    const std::size_t need = h.workspace_size(p ? p->threads() : 1).bytes();
    auto w = Workspace::create(need);
    REQUIRE(w.ok());
    CHECK(run(h, in.view(), out, w.value().memory().subspan(0, need - 1), p) ==
          Status::invalid_argument);
    CHECK(all_zero(out));
    heads::HeadInputs<Scalar> missing = in.view();
    missing.lowdim = nullptr;
    CHECK(run(h, missing, out, w.value().memory(), p) == Status::invalid_argument);
    CHECK(all_zero(out));
  }
}

TEST_CASE_TEMPLATE("a missing or misshaped tensor is a load error naming it and both shapes", C,
                   ADAPT3R_HEAD_CASES) {
  using Head = typename C::Head;
  const std::string name = C::kTensor.name;
  const SmallModel m(C::kSmall);
  {
    std::vector<Tensor> tensors;
    for (const auto& t : m.tensors)
      if (t.name != name) tensors.push_back(t);
    REQUIRE(tensors.size() + 1 == m.tensors.size());
    auto ws = heads_test::store(tensors, m.config);
    auto h = Head::load(ws, heads_test::head_config(ws));
    REQUIRE_FALSE(h.ok());
    CHECK(h.error().code == ErrorCode::tensor_not_found);
    CHECK_MESSAGE(contains(h.error().message,
                           "'" + name + "' (expected shape " + C::kTensor.expected_shape + ")"),
                  h.error().message);
  }
  {
    std::vector<Tensor> tensors = m.tensors;
    for (auto& t : tensors)
      if (t.name == name) {
        t.shape = {2, 2};
        t.values.assign(4, 1.0f);
      }
    auto ws = heads_test::store(tensors, m.config);
    auto h = Head::load(ws, heads_test::head_config(ws));
    REQUIRE_FALSE(h.ok());
    CHECK(h.error().code == ErrorCode::shape_mismatch);
    CHECK_MESSAGE(contains(h.error().message, "'" + name + "'"), h.error().message);
    CHECK_MESSAGE(contains(h.error().message, std::string("expected shape ") +
                                                  C::kTensor.expected_shape + ", got [2, 2]"),
                  h.error().message);
  }
}

TEST_CASE("dp: with bf16 weights, forward and a UNet pass allocate nothing on 1 and 2 threads") {
  std::vector<std::byte> storage;
  std::string head;
  const SmallModel small(DiffusionCase<float>::kSmall);
  auto ws = test::kReduced ? heads_test::store(small.tensors, small.config)
                           : dptest::paper_store(storage, head);
  const auto h = test::kReduced ? dptest::load_head<float>(ws, heads_test::head_config(ws),
                                                           heads::WeightPrecision::bfloat16)
                                : dptest::load_head<float>(ws, dptest::Json(head).reader(),
                                                           heads::WeightPrecision::bfloat16);
  const Inputs<float> in(h);
  const auto n = static_cast<std::size_t>(h.chunk_size() * h.action_dim());
  std::vector<float> actions(n), eps(n),
      cond(static_cast<std::size_t>(h.unet().config().global_cond_dim), 0.1f);
  for (int threads : {1, 2}) {
    ThreadPool pool(threads);
    auto work = Workspace::create(h.workspace_size(threads).bytes());
    auto uwork = Workspace::create(h.unet_workspace_size(threads).bytes());
    REQUIRE((work.ok() && uwork.ok()));
    Status s = Status::invalid_argument, u = Status::invalid_argument;
    const long allocs = allocations_during([&] {
      s = h.forward(in.view(), actions.data(), work.value().memory(), &pool);
      u = h.unet_forward(in.noise.data(), 90, cond.data(), eps.data(), uwork.value().memory(),
                         &pool);
    });
    CHECK(s == Status::ok);
    CHECK(u == Status::ok);
    CHECK_MESSAGE(allocs == 0, threads << " threads: " << allocs << " allocations");
  }
}
