// SPDX-License-Identifier: MIT
// The encoder's properties, checked the same way for every configuration of the end-to-end
// fixtures (crop on/off, fp16 and native deprojection, hidden 60 and 120, feature and no
// downsampling): encode allocates nothing, gives the same bits on 1 and 3 threads, and a pose
// that is not rigid or not finite gives invalid_pose with finite outputs; and the parts' forward
// passes allocate nothing at the reference size. A counting global operator new (this TU
// replaces it for the whole executable) and Eigen's malloc check.
#include <doctest/doctest.h>

#include <Eigen/Core>
#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <new>
#include <string>
#include <type_traits>
#include <vector>

#include "adapt3r/compute/thread_pool.hpp"
#include "adapt3r/compute/workspace.hpp"
#include "adapt3r/core/finite.hpp"
#include "adapt3r/encoder/adapt3r_encoder.hpp"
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
      s = ex.value().forward(x.data(), 512, mask.get(), y.data(), mem.value().memory(), &pool,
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
      s1 = mlp.value().forward(low.data(), 1, z.data(), mem.value().memory(), &pool);
      s2 = task.value().forward(emb.data(), t.data(), mem.value().memory(), &pool);
      s3 = lang.value().forward(t.data(), l.data(), mem.value().memory(), &pool);
    });
    CHECK(s1 == Status::ok);
    CHECK(s2 == Status::ok);
    CHECK(s3 == Status::ok);
    CHECK(n == 0);
  }
}

// Every configuration in float; double (twice the time) on the reference configuration. One and
// three threads: an uneven split of every parallel loop on this 2-core machine.
TEST_CASE_TEMPLATE(
    "every fixture configuration encodes without allocating, the same bits on 1 and 3 threads",
    Scalar, float, double) {
  for (const char* cfg : encoder_test::configs()) {
    if (std::is_same_v<Scalar, double> && std::string(cfg) != encoder_test::main_config()) continue;
    CAPTURE(cfg);
    encoder_test::Fixture f = encoder_test::open_fixture(cfg);
    const auto enc = encoder_test::load_encoder<Scalar>(f);
    std::vector<Scalar> z1;
    std::vector<std::int64_t> idx1;
    for (int threads : {1, 3}) {
      CAPTURE(threads);
      auto w = enc.make_workspace(threads);
      REQUIRE(w.ok());
      Status s = Status::invalid_argument;
      const long allocs =
          adapt3r::test::allocations_during([&] { s = enc.encode(f.obs.view, w.value()); });
      CHECK((s == Status::ok || s == Status::too_few_points));
      CHECK_MESSAGE(allocs == 0, allocs << " allocations");
      const auto z = w.value().perception();
      const auto idx = w.value().fps_indices();
      REQUIRE(adapt3r::all_finite(z));
      if (z1.empty()) {
        z1.assign(z.begin(), z.end());
        idx1.assign(idx.begin(), idx.end());
      } else {
        CHECK(std::memcmp(z1.data(), z.data(), z.size() * sizeof(Scalar)) == 0);
        CHECK(std::equal(idx1.begin(), idx1.end(), idx.begin(), idx.end()));
      }
    }
  }
}

TEST_CASE_TEMPLATE(
    "every fixture configuration answers bad camera data with a status and finite outputs: a "
    "non-rigid or non-finite pose is invalid_pose, a non-finite lens coefficient "
    "invalid_intrinsics; a finite lens encodes without allocating, the same bits on 1 and 3 "
    "threads",
    Scalar, float, double) {
  for (const char* cfg : encoder_test::configs()) {
    CAPTURE(cfg);
    encoder_test::Fixture f = encoder_test::open_fixture(cfg);
    const auto enc = encoder_test::load_encoder<Scalar>(f);
    auto w = enc.make_workspace(1);
    REQUIRE(w.ok());
    for (float bad : {std::numeric_limits<float>::quiet_NaN(), 2.0f}) {
      CAPTURE(bad);
      std::vector<float> extrinsics(f.obs.view.extrinsics.begin(), f.obs.view.extrinsics.end());
      extrinsics[0] = bad;  // R[0][0]: NaN, or a scale that makes R not a rotation
      Observation obs = f.obs.view;
      obs.extrinsics = Span<const float>(extrinsics.data(), extrinsics.size());
      CHECK(enc.encode(obs, w.value()) == Status::invalid_pose);
      CHECK(adapt3r::all_finite(w.value().perception()));
    }
    const std::size_t C = f.obs.view.n_cam;
    std::vector<float> k(5 * C, 0.0f);
    for (std::size_t c = 0; c < C; ++c) k[5 * c] = 0.1f, k[5 * c + 1] = -0.05f;
    Observation obs = f.obs.view;
    obs.distortion = Span<const float>(k.data(), k.size());
    for (std::size_t c = 0; c < C; ++c) obs.distortion_model[c] = DistortionModel::brown_conrady;
    auto w3 = enc.make_workspace(3);
    REQUIRE(w3.ok());
    Status s = Status::invalid_argument, s3 = Status::invalid_argument;
    const long allocs = adapt3r::test::allocations_during([&] {
      s = enc.encode(obs, w.value());
      s3 = enc.encode(obs, w3.value());
    });
    CHECK_MESSAGE(allocs == 0, allocs << " allocations with a lens");
    CHECK((s == Status::ok || s == Status::too_few_points));
    CHECK(s3 == s);
    const auto z = w.value().perception(), z3 = w3.value().perception();
    CHECK(adapt3r::all_finite(z));
    CHECK(std::memcmp(z.data(), z3.data(), z.size() * sizeof(Scalar)) == 0);  // 1 and 3 threads
    k[1] = std::numeric_limits<float>::quiet_NaN();
    CHECK(enc.encode(obs, w.value()) == Status::invalid_intrinsics);
    CHECK(adapt3r::all_finite(w.value().perception()));
  }
}
