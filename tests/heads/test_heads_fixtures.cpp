// SPDX-License-Identifier: MIT
// ActHead and BakuHead match the authors' modules (tools/reference/authors_heads.py, run by
// PyTorch) at the paper sizes (C = 10, 16 / 15, 16) and at small non-default configurations, in
// float and double.
#include <doctest/doctest.h>

#include <cstring>
#include <string>
#include <type_traits>
#include <vector>

#include "adapt3r/compute/thread_pool.hpp"
#include "adapt3r/compute/workspace.hpp"
#include "adapt3r/heads/act.hpp"
#include "adapt3r/heads/baku.hpp"
#include "heads_test_support.hpp"
#include "nn/fixture.hpp"

using namespace adapt3r;

namespace {

/// The fixture's model: the stored file itself when it carries weights (loaded from disk exactly
/// like an exported model), else a file built in memory from its hash recipe.
model::WeightStore store_for(const std::string& rel, const fixture::File& f) {
  if (f.has("act_model.query_embed.weight") || f.has("trunk._action_token")) {
    auto ws = model::WeightStore::open(std::string(ADAPT3R_TEST_DATA_DIR) + "/" + rel);
    REQUIRE_MESSAGE(ws.ok(), (ws.ok() ? "" : ws.error().what()));
    // The fixture's inputs and expected outputs travel in the same file, and an exported model
    // also holds the encoder and normaliser, which other modules load.
    for (const char* other : {"z_perc", "z_low", "lang", "actions", "encoder.", "normalizer."})
      ws.value().ignore_prefix(other);
    return std::move(ws).value();
  }
  return heads_test::store(heads_test::recipe_tensors(std::string(rel)), f.meta("adapt3r.config"));
}

template <class Head, class Scalar>
void check_head(const std::string& rel) {
  const fixture::File f(rel);
  auto ws = store_for(rel, f);
  auto head = Head::load(ws, heads_test::head_config(ws));
  REQUIRE_MESSAGE(head.ok(), (head.ok() ? "" : head.error().what()));
  const auto used = ws.check_all_used();
  CHECK_MESSAGE(used.ok(), (used.ok() ? "" : used.error().what()));
  const Head& h = head.value();

  const auto z_perc = fixture::as<Scalar>(f.get<float>("z_perc"));
  const auto z_low = fixture::as<Scalar>(f.get<float>("z_low"));
  const auto lang = fixture::as<Scalar>(f.get<float>("lang"));
  const heads::HeadInputs<Scalar> in{z_perc.data(), z_low.data(), lang.data()};
  const std::size_t n = static_cast<std::size_t>(h.chunk_size() * h.action_dim());
  REQUIRE(f.shape("actions") ==
          std::vector<std::uint64_t>{static_cast<std::uint64_t>(h.chunk_size()),
                                     static_cast<std::uint64_t>(h.action_dim())});

  std::vector<Scalar> one(n), two(n);
  {
    auto w = Workspace::create(h.workspace_size(1).bytes());
    REQUIRE(w.ok());
    CHECK(h.forward(in, one.data(), w.value().memory()) == Status::ok);
  }
  ThreadPool pool(2);
  {
    auto w = Workspace::create(h.workspace_size(pool.threads()).bytes());
    REQUIRE(w.ok());
    CHECK(h.forward(in, two.data(), w.value().memory(), &pool) == Status::ok);
  }
  if (std::is_same_v<Scalar, float>) {
    fixture::check_close(rel, one.data(), f.get<float>("actions"));
  } else {
    fixture::check_close(rel, one.data(), f.get<double>("actions_f64"));
  }
  CHECK_MESSAGE(std::memcmp(one.data(), two.data(), n * sizeof(Scalar)) == 0,
                "1 and 2 threads must give bitwise identical actions");
  CHECK(h.flops() > 0);
}

}  // namespace

TEST_CASE_TEMPLATE("ActHead matches PyTorch's DETRVAE at the paper size, chunk 10", Scalar, float,
                   double) {
  check_head<heads::ActHead<Scalar>, Scalar>("heads/act_c10.safetensors");
}
TEST_CASE_TEMPLATE("ActHead matches PyTorch's DETRVAE at the default chunk 16", Scalar, float,
                   double) {
  check_head<heads::ActHead<Scalar>, Scalar>("heads/act_c16.safetensors");
}
TEST_CASE_TEMPLATE(
    "ActHead matches PyTorch at a small config (D 32, 4 heads, 2 enc / 3 dec layers, FFN 48, A 4)",
    Scalar, float, double) {
  check_head<heads::ActHead<Scalar>, Scalar>("heads/act_small.safetensors");
}
TEST_CASE_TEMPLATE(
    "BakuHead matches PyTorch's GPTTrunk + DeterministicHead at the paper size, chunk 15", Scalar,
    float, double) {
  check_head<heads::BakuHead<Scalar>, Scalar>("heads/baku_c15.safetensors");
}
TEST_CASE_TEMPLATE("BakuHead matches PyTorch at the default chunk 16", Scalar, float, double) {
  check_head<heads::BakuHead<Scalar>, Scalar>("heads/baku_c16.safetensors");
}
TEST_CASE_TEMPLATE(
    "BakuHead matches PyTorch at a small config (embed 24, width 32, 3 layers, 2 heads, 3-layer "
    "head)",
    Scalar, float, double) {
  check_head<heads::BakuHead<Scalar>, Scalar>("heads/baku_small.safetensors");
}

TEST_CASE_TEMPLATE(
    "BakuHead loads a model file written by tools/export_checkpoint.py and matches PyTorch on it",
    Scalar, float, double) {
  check_head<heads::BakuHead<Scalar>, Scalar>("heads/baku_export_small.safetensors");
}

TEST_CASE("the C++ hash recipe reproduces the weights the generator stored, bit for bit") {
  for (const char* rel : {"heads/act_small.safetensors", "heads/baku_small.safetensors"}) {
    const fixture::File f(rel);
    auto st = io::Safetensors::open(std::string(ADAPT3R_TEST_DATA_DIR) + "/" + rel);
    REQUIRE(st.ok());
    const auto stored = heads_test::stored_tensors(st.value());
    const auto rebuilt = heads_test::recipe_tensors(std::string(rel));
    REQUIRE(stored.size() == rebuilt.size());
    std::size_t bad = 0;
    for (const auto& r : rebuilt) {
      const io::TensorInfo* t = st.value().find(r.name);
      REQUIRE_MESSAGE(t != nullptr, r.name);
      auto v = io::read_vector<float>(*t);
      REQUIRE(v.ok());
      if (v.value() != r.values || t->shape != r.shape) ++bad;
    }
    CHECK_MESSAGE(bad == 0, rel);
  }
}
