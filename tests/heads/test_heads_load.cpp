// SPDX-License-Identifier: MIT
// ACT and BAKU specifics of loading (training-only tensors, config checks, the causal mask) and of
// bad inputs (overflow inside the head, BAKU's bounds); what every head shares is in
// test_head_properties.cpp.
#include <doctest/doctest.h>

#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "adapt3r/compute/workspace.hpp"
#include "adapt3r/heads/act.hpp"
#include "adapt3r/heads/baku.hpp"
#include "heads_test_support.hpp"
#include "nn/fixture.hpp"

using namespace adapt3r;
using heads_test::Tensor;

namespace {

using Case = heads_test::SmallModel;
Case small(const char* rel) { return Case(rel); }

Tensor* find(Case& c, const std::string& name) {
  for (auto& t : c.tensors)
    if (t.name == name) return &t;
  FAIL("no tensor " << name);
  return nullptr;
}

template <class Head>
Error load_error(const Case& c) {
  auto ws = heads_test::store(c.tensors, c.config);
  auto h = Head::load(ws, heads_test::head_config(ws));
  REQUIRE_FALSE(h.ok());
  return h.error();
}

using heads_test::contains;

template <class Head>
std::vector<float> run(const Case& c, const std::vector<float>& token, Status expected) {
  auto ws = heads_test::store(c.tensors, c.config);
  auto h = Head::load(ws, heads_test::head_config(ws));
  REQUIRE(h.ok());
  std::vector<float> out(static_cast<std::size_t>(h.value().chunk_size() * h.value().action_dim()),
                         7.0f);
  auto w = Workspace::create(h.value().workspace_size(1).bytes());
  REQUIRE(w.ok());
  const std::vector<float> ok_token(token.size(), 0.5f);
  const heads::HeadInputs<float> in{token.data(), ok_token.data(), ok_token.data()};
  CHECK(h.value().forward(in, out.data(), w.value().memory()) == expected);
  return out;
}

using heads_test::all_zero;

}  // namespace

TEST_CASE(
    "ACT ignores exactly the training-only tensors: an unknown one is still reported as unused") {
  Case c = small("heads/act_small.safetensors");
  c.tensors.push_back({"act_model.transformer.decoder.extra", {2}, {1.0f, 2.0f}});
  auto ws = heads_test::store(c.tensors, c.config);
  auto h = heads::ActHead<float>::load(ws, heads_test::head_config(ws));
  REQUIRE(h.ok());
  const auto used = ws.check_all_used();
  REQUIRE_FALSE(used.ok());
  CHECK(used.error().code == ErrorCode::unexpected_tensor);
  CHECK_MESSAGE(contains(used.error().message, "act_model.transformer.decoder.extra"),
                used.error().message);
}

TEST_CASE("ACT with pre_norm or a head count that does not divide the width is an invalid config") {
  Case c = small("heads/act_small.safetensors");
  const std::string cfg = c.config;
  c.config.replace(c.config.find("\"pre_norm\":false"), 16, "\"pre_norm\":true");
  Error e = load_error<heads::ActHead<float>>(c);
  CHECK(e.code == ErrorCode::invalid_config);
  CHECK_MESSAGE(contains(e.message, "pre_norm"), e.message);
  c.config = cfg;
  c.config.replace(c.config.find("\"n_heads\":4"), 11, "\"n_heads\":5");
  e = load_error<heads::ActHead<float>>(c);
  CHECK(e.code == ErrorCode::invalid_config);
  CHECK_MESSAGE(contains(e.message, "n_heads"), e.message);
}

TEST_CASE(
    "a BAKU causal-mask buffer that is not the lower triangle is rejected, naming the entry") {
  Case c = small("heads/baku_small.safetensors");
  Tensor* m = find(c, "trunk._policy.transformer.h.2.attn.bias");
  m->values[0 * 9 + 1] = 1.0f;
  const Error e = load_error<heads::BakuHead<float>>(c);
  CHECK(e.code == ErrorCode::invalid_config);
  CHECK_MESSAGE(contains(e.message, "'trunk._policy.transformer.h.2.attn.bias'"), e.message);
  CHECK_MESSAGE(contains(e.message, "[0, 0, 0, 1]"), e.message);
}

TEST_CASE(
    "finite inputs that overflow inside the head give non_finite_output and all-zero actions") {
  const Case act = small("heads/act_small.safetensors");
  CHECK(all_zero(
      run<heads::ActHead<float>>(act, std::vector<float>(32, 3e38f), Status::non_finite_output)));
  // BAKU's LayerNorms absorb huge tokens; huge (finite) token-projection weights overflow it.
  Case baku = small("heads/baku_small.safetensors");
  for (float& w : find(baku, "trunk._policy.transformer.wte.weight")->values) w = 3e38f;
  CHECK(all_zero(
      run<heads::BakuHead<float>>(baku, std::vector<float>(24, 10.0f), Status::non_finite_output)));
}

TEST_CASE("BAKU actions lie in [-1, 1] even for large inputs (tanh, then the reference's clamp)") {
  const Case baku = small("heads/baku_small.safetensors");
  const auto out = run<heads::BakuHead<float>>(baku, std::vector<float>(24, 1e4f), Status::ok);
  for (float v : out) CHECK((v >= -1.0f && v <= 1.0f));
}

TEST_CASE(
    "an ACT model file written by tools/export_checkpoint.py loads, and every act_model tensor is "
    "accounted for") {
  auto ws = model::WeightStore::open(std::string(ADAPT3R_TEST_DATA_DIR) +
                                     "/encoder/roundtrip_act_libero.safetensors");
  REQUIRE_MESSAGE(ws.ok(), (ws.ok() ? "" : ws.error().what()));
  auto h = heads::ActHead<float>::load(ws.value(), heads_test::head_config(ws.value()));
  REQUIRE_MESSAGE(h.ok(), (h.ok() ? "" : h.error().what()));
  // The encoder and normaliser tensors belong to other modules; everything else must be used or ignored.
  ws.value().ignore_prefix("encoder.");
  ws.value().ignore_prefix("normalizer.");
  const auto used = ws.value().check_all_used();
  CHECK_MESSAGE(used.ok(), (used.ok() ? "" : used.error().what()));
  const std::vector<float> token(static_cast<std::size_t>(h.value().token_dim()), 0.1f);
  std::vector<float> out(static_cast<std::size_t>(h.value().chunk_size() * h.value().action_dim()));
  auto w = Workspace::create(h.value().workspace_size(1).bytes());
  REQUIRE(w.ok());
  CHECK(h.value().forward({token.data(), token.data(), token.data()}, out.data(),
                          w.value().memory()) == Status::ok);
}
