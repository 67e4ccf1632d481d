// SPDX-License-Identifier: MIT
// The encoder parts' forward passes allocate nothing: a counting global operator new (this TU
// replaces it for the whole executable) and Eigen's malloc check, on 1 and 2 threads.
#include <doctest/doctest.h>

#include <Eigen/Core>
#include <atomic>
#include <cstdlib>
#include <new>
#include <vector>

#include "adapt3r/compute/thread_pool.hpp"
#include "adapt3r/compute/workspace.hpp"
#include "adapt3r/encoder/attention_extractor.hpp"
#include "adapt3r/encoder/lang_proj.hpp"
#include "adapt3r/encoder/mlp_proj.hpp"
#include "adapt3r/encoder/task_encoder.hpp"
#include "encoder_test_support.hpp"

#include "support/allocation_counter.hpp"

using namespace adapt3r;
using namespace encoder_test;

namespace {
std::vector<int>* volatile g_sink = nullptr;

using adapt3r::test::allocations_during;
}  // namespace

TEST_CASE("the allocation counter sees a heap allocation (so a zero below means none happened)") {
  const long n = allocations_during([] {
    g_sink = new std::vector<int>(16);
    delete g_sink;
  });
  CHECK(n >= 2);
}

TEST_CASE_TEMPLATE("the reference-size pooling (512 x 180, hidden 256, 4 heads) allocates nothing",
                   Scalar, float, double) {
  std::vector<std::byte> storage;
  auto ws = reference_size_store(storage);
  auto cfg = encoder::AttentionExtractorConfig::read(ws.config().object("encoder").value());
  REQUIRE(cfg.ok());
  auto ex = encoder::AttentionExtractor<Scalar>::load(ws, cfg.value());
  REQUIRE(ex.ok());
  const auto xf = reference_size_input();
  const std::vector<Scalar> x(xf.begin(), xf.end());
  const auto mask = reference_size_mask();
  std::vector<Scalar> y(256), attn(4 * 512);
  for (int threads : {1, 2}) {
    CAPTURE(threads);
    ThreadPool pool(threads);
    auto mem = Workspace::create(ex.value().workspace_size(512, threads).bytes());
    REQUIRE(mem.ok());
    Status s = Status::invalid_argument;
    const long n = allocations_during([&] {
      s = ex.value().forward(x.data(), 512, mask.get(), y.data(), mem.value().bytes(), &pool,
                             attn.data());
    });
    CHECK(s == Status::ok);
    CHECK(n == 0);
  }
}

TEST_CASE("the lowdim MLPProj, task encoder and lang_proj allocate nothing") {
  auto ws = open_store("roundtrip_act_libero.safetensors");
  auto enc = ws.config().object("encoder").value();
  auto mlp = encoder::MLPProj<float>::load(ws, encoder::MLPProjConfig::read(enc).value());
  auto task = encoder::TaskEncoder<float>::load(ws, encoder::TaskEncoderConfig::read(enc).value());
  auto lang = encoder::LangProj<float>::load(ws, enc);
  REQUIRE(mlp.ok());
  REQUIRE(task.ok());
  REQUIRE(lang.ok());
  CHECK(mlp.value().config().num_layers == 3);
  for (int threads : {1, 2}) {
    ThreadPool pool(threads);
    auto mem = Workspace::create(std::max({mlp.value().workspace_size(1, threads).bytes(),
                                           task.value().workspace_size(threads).bytes(),
                                           lang.value().workspace_size(threads).bytes()}));
    REQUIRE(mem.ok());
    std::vector<float> low(5, 0.25f), z(24), emb(512, 0.1f), t(24), l(12);
    Status s1 = Status::invalid_argument, s2 = s1, s3 = s1;
    const long n = allocations_during([&] {
      s1 = mlp.value().forward(low.data(), 1, z.data(), mem.value().bytes(), &pool);
      s2 = task.value().forward(emb.data(), t.data(), mem.value().bytes(), &pool);
      s3 = lang.value().forward(t.data(), l.data(), mem.value().bytes(), &pool);
    });
    CHECK(s1 == Status::ok);
    CHECK(s2 == Status::ok);
    CHECK(s3 == Status::ok);
    CHECK(n == 0);
  }
}
