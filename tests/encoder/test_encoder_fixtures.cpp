// SPDX-License-Identifier: MIT
// The encoder's small parts against PyTorch (fixtures from tools/fixtures/pooling.py), float32
// and float64, and the exporter round trip: model files written by tools/export_checkpoint.py.
#include <doctest/doctest.h>

#include <cstdio>
#include <string>
#include <vector>

#include "adapt3r/compute/thread_pool.hpp"
#include "adapt3r/compute/workspace.hpp"
#include "adapt3r/encoder/attention_extractor.hpp"
#include "adapt3r/encoder/lang_proj.hpp"
#include "adapt3r/encoder/mlp_proj.hpp"
#include "adapt3r/encoder/task_encoder.hpp"
#include "encoder_test_support.hpp"

using namespace adapt3r;
using namespace encoder_test;
using encoder::AttentionExtractor;
using encoder::AttentionExtractorConfig;
using Index = std::ptrdiff_t;

namespace {

template <class Scalar>
constexpr double tolerance() {
  // float32: the bound (1e-5 of the output scale); float64 against PyTorch's float64 run
  // of the same values: only summation order differs.
  return std::is_same_v<Scalar, float> ? 1e-5 : 1e-12;
}
template <class Scalar>
const char* expected_name(const char* f32, const char* f64) {
  return std::is_same_v<Scalar, float> ? f32 : f64;
}

struct PoolingRun {
  Status status = Status::ok;
  std::vector<double> y, attn;
};

template <class Scalar>
PoolingRun run_pooling(const AttentionExtractor<Scalar>& ex, const std::vector<Scalar>& x, Index M,
                       const bool* mask, ThreadPool* pool) {
  const int threads = pool ? pool->threads() : 1;
  auto ws = Workspace::create(ex.workspace_size(M, threads).bytes());
  REQUIRE(ws.ok());
  std::vector<Scalar> y(static_cast<std::size_t>(ex.config().out_channels));
  std::vector<Scalar> attn(static_cast<std::size_t>(ex.config().num_heads * M));
  PoolingRun r;
  r.status = ex.forward(x.data(), M, mask, y.data(), ws.value().memory(), pool, attn.data());
  r.y.assign(y.begin(), y.end());
  r.attn.assign(attn.begin(), attn.end());
  return r;
}

const char* const kPoolingCases[] = {"layernorm", "heads8_final_ln", "one_head_nomask",
                                     "all_masked"};

}  // namespace

TEST_CASE_TEMPLATE(
    "attention pooling matches PyTorch at every fixture configuration, on 1 and 2 threads", Scalar,
    float, double) {
  ThreadPool pool2(2);
  for (const std::string name : kPoolingCases) {
    CAPTURE(name);
    auto ws = open_store("pooling_" + name + ".safetensors");
    auto enc = ws.config().object("encoder");
    REQUIRE(enc.ok());
    auto cfg = AttentionExtractorConfig::read(enc.value());
    REQUIRE_MESSAGE(cfg.ok(), (cfg.ok() ? std::string() : cfg.error().what()));
    auto ex = AttentionExtractor<Scalar>::load(ws, cfg.value());
    REQUIRE_MESSAGE(ex.ok(), (ex.ok() ? std::string() : ex.error().what()));
    const Index M = static_cast<Index>(ws.file().find("x")->shape[0]);
    auto x = ws.load_vector<Scalar>(
        "x", {static_cast<std::uint64_t>(M), static_cast<std::uint64_t>(cfg.value().in_channels)});
    REQUIRE(x.ok());
    auto mask = load_mask(ws.file(), "mask");
    const std::uint64_t out = static_cast<std::uint64_t>(cfg.value().out_channels);
    const std::uint64_t nq = static_cast<std::uint64_t>(cfg.value().num_heads);
    auto y = ws.load_vector<double>(expected_name<Scalar>("y", "y_f64"), {out});
    auto attn = ws.load_vector<double>(expected_name<Scalar>("attn", "attn_f64"),
                                       {nq, static_cast<std::uint64_t>(M)});
    REQUIRE(y.ok());
    REQUIRE(attn.ok());
    ws.ignore_prefix("mask");
    // Every tensor of the fixture is either the extractor's or a test input/expectation.
    ws.ignore_prefix("y");
    ws.ignore_prefix("attn");
    CHECK(ws.check_all_used().ok());

    const bool all_masked = name == "all_masked";
    const PoolingRun r1 = run_pooling(ex.value(), x.value(), M, mask.get(), nullptr);
    const PoolingRun r2 = run_pooling(ex.value(), x.value(), M, mask.get(), &pool2);
    CHECK(r1.status == (all_masked ? Status::fully_masked : Status::ok));
    const double e_y = rel_err(r1.y, y.value()), e_a = rel_err(r1.attn, attn.value());
    MESSAGE(name << " (" << (sizeof(Scalar) == 4 ? "float32" : "float64") << ", M = " << M
                 << "): max |y - torch| = " << abs_err(r1.y, y.value())
                 << ", relative to max |torch| = " << e_y << "; attention weights " << e_a);
    CHECK(e_y <= tolerance<Scalar>());
    CHECK(e_a <= tolerance<Scalar>());
    // The GEMM's partition never changes a result: two threads give the same bits.
    CHECK(r2.status == r1.status);
    CHECK(r2.y == r1.y);
  }
}

TEST_CASE_TEMPLATE(
    "attention pooling at the reference size (512 x 180, hidden 256, 4 heads) matches PyTorch",
    Scalar, float, double) {
  std::vector<std::byte> storage;
  auto ws = reference_size_store(storage);
  auto enc = ws.config().object("encoder");
  REQUIRE(enc.ok());
  auto cfg = AttentionExtractorConfig::read(enc.value());
  REQUIRE(cfg.ok());
  CHECK(cfg.value().in_channels == 180);
  auto ex = AttentionExtractor<Scalar>::load(ws, cfg.value());
  REQUIRE(ex.ok());
  CHECK(ws.check_all_used().ok());
  const auto xf = reference_size_input();
  const std::vector<Scalar> x(xf.begin(), xf.end());
  const auto mask = reference_size_mask();
  const Expected expected("pooling_reference_size.safetensors");
  const auto y = expected.get<double>(expected_name<Scalar>("y", "y_f64"));
  const auto attn = expected.get<double>(expected_name<Scalar>("attn", "attn_f64"));
  ThreadPool pool2(2);
  for (ThreadPool* pool : {static_cast<ThreadPool*>(nullptr), &pool2}) {
    const PoolingRun r = run_pooling(ex.value(), x, 512, mask.get(), pool);
    CHECK(r.status == Status::ok);
    const double e_y = rel_err(r.y, y), e_a = rel_err(r.attn, attn);
    MESSAGE("reference size (" << (sizeof(Scalar) == 4 ? "float32" : "float64") << ", "
                               << (pool ? 2 : 1)
                               << " threads): max |y - torch| = " << abs_err(r.y, y)
                               << ", relative to max |torch| = " << e_y << "; attention " << e_a);
    CHECK(e_y <= tolerance<Scalar>());
    CHECK(e_a <= tolerance<Scalar>());
  }
}

// ------------------------------------------------------------------------------- round trip
namespace {
template <class Scalar>
struct PartsT {
  AttentionExtractor<Scalar> pooling;
  encoder::MLPProj<Scalar> lowdim;
  encoder::TaskEncoder<Scalar> task;
  encoder::LangProj<Scalar> lang;
};

template <class Scalar>
PartsT<Scalar> load_parts(model::WeightStore& ws) {
  auto enc = ws.config().object("encoder");
  REQUIRE(enc.ok());
  auto pc = AttentionExtractorConfig::read(enc.value());
  REQUIRE_MESSAGE(pc.ok(), (pc.ok() ? std::string() : pc.error().what()));
  auto lc = encoder::MLPProjConfig::read(enc.value());
  REQUIRE_MESSAGE(lc.ok(), (lc.ok() ? std::string() : lc.error().what()));
  auto tc = encoder::TaskEncoderConfig::read(enc.value());
  REQUIRE_MESSAGE(tc.ok(), (tc.ok() ? std::string() : tc.error().what()));
  auto p = AttentionExtractor<Scalar>::load(ws, pc.value());
  REQUIRE_MESSAGE(p.ok(), (p.ok() ? std::string() : p.error().what()));
  auto l = encoder::MLPProj<Scalar>::load(ws, lc.value());
  REQUIRE_MESSAGE(l.ok(), (l.ok() ? std::string() : l.error().what()));
  auto t = encoder::TaskEncoder<Scalar>::load(ws, tc.value());
  REQUIRE_MESSAGE(t.ok(), (t.ok() ? std::string() : t.error().what()));
  auto g = encoder::LangProj<Scalar>::load(ws, enc.value());
  REQUIRE_MESSAGE(g.ok(), (g.ok() ? std::string() : g.error().what()));
  return {std::move(p).value(), std::move(l).value(), std::move(t).value(), std::move(g).value()};
}

template <class Scalar>
std::vector<double> to_double(const std::vector<Scalar>& v) {
  return {v.begin(), v.end()};
}
}  // namespace

TEST_CASE_TEMPLATE(
    "exported model files run the encoder's small parts as PyTorch does (raw and EMA weights)",
    Scalar, float, double) {
  for (const std::string name : {"act_libero", "dp_mimicgen_ema"}) {
    CAPTURE(name);
    auto ws = open_store("roundtrip_" + name + ".safetensors");
    const Expected exp(std::string("roundtrip_") + name + "_expected.safetensors");
    auto parts = load_parts<Scalar>(ws);

    // Everything else in the file belongs to the parts later issues build (backbone, FPN, crop
    // boxes, heads, normalizer): nothing is left over.
    for (const char* p :
         {"encoder.backbone.", "encoder.feature_pyramid.", "encoder.boundaries",
          "encoder.hand_frame_boundaries", "act_model.", "networks.", "normalizer."})
      ws.ignore_prefix(p);
    auto unused = ws.check_all_used();
    CHECK_MESSAGE(unused.ok(), (unused.ok() ? std::string() : unused.error().what()));

    const auto& pc = parts.pooling.config();
    const auto M = static_cast<Index>(exp.dim("points", 0));
    REQUIRE(exp.dim("points", 1) == static_cast<std::uint64_t>(pc.in_channels));
    const auto x = exp.get<Scalar>("points");
    auto mask = load_mask(exp.file(), "mask");
    const std::size_t ws_bytes =
        std::max({parts.pooling.workspace_size(M).bytes(), parts.lowdim.workspace_size(1).bytes(),
                  parts.task.workspace_size().bytes(), parts.lang.workspace_size().bytes()});
    auto mem = Workspace::create(ws_bytes);
    REQUIRE(mem.ok());

    std::vector<Scalar> z(static_cast<std::size_t>(pc.out_channels));
    CHECK(parts.pooling.forward(x.data(), M, mask.get(), z.data(), mem.value().memory()) ==
          Status::ok);
    CHECK(rel_err(to_double(z), exp.get<double>("z_perc")) <= 1e-5);

    const auto& lc = parts.lowdim.config();
    REQUIRE(exp.dim("lowdim", 1) == static_cast<std::uint64_t>(lc.input_size));
    const auto low = exp.get<Scalar>("lowdim");
    std::vector<Scalar> zl(static_cast<std::size_t>(lc.output_size));
    CHECK(parts.lowdim.forward(low.data(), 1, zl.data(), mem.value().memory()) == Status::ok);
    CHECK(rel_err(to_double(zl), exp.get<double>("z_low")) <= 1e-5);

    const auto& tc = parts.task.config();
    std::vector<Scalar> t(static_cast<std::size_t>(tc.embed_dim));
    if (tc.type == encoder::TaskInput::vector) {
      REQUIRE(exp.dim("task_emb", 0) == static_cast<std::uint64_t>(tc.input_dim));
      const auto e = exp.get<Scalar>("task_emb");
      CHECK(parts.task.forward(e.data(), t.data(), mem.value().memory()) == Status::ok);
    } else {
      const auto id = exp.get<std::int64_t>("task_id");
      REQUIRE(id.size() == 1);
      CHECK(parts.task.forward(id[0], t.data()) == Status::ok);
    }
    CHECK(rel_err(to_double(t), exp.get<double>("task_token")) <= 1e-5);

    std::vector<Scalar> l(static_cast<std::size_t>(parts.lang.out_features()));
    CHECK(parts.lang.forward(t.data(), l.data(), mem.value().memory()) == Status::ok);
    CHECK(rel_err(to_double(l), exp.get<double>("lang_feature")) <= 1e-5);
  }
}

TEST_CASE(
    "exported metadata records the architecture, the weight choice and the normalizer tensors") {
  auto act = open_store("roundtrip_act_libero.safetensors");
  auto cfg = act.config();
  CHECK(cfg.string("source").value() == "pairlab/Adapt3R@9563f06");
  CHECK(cfg.string("weights").value() == "raw");
  auto head = cfg.object("head");
  REQUIRE(head.ok());
  CHECK(head.value().string("type").value() == "act");
  CHECK(head.value().integer("chunk_size").value() == 8);
  auto norm = cfg.object("normalizer");
  REQUIRE(norm.ok());
  CHECK(norm.value().string("mode").value() == "limits");
  CHECK(norm.value().strings("keys").value() ==
        std::vector<std::string>{"actions", "robot0_eef_pos", "robot0_gripper_qpos"});
  // Statistics keep their original shapes: actions per chunk position [C, A], lowdim [1, d].
  CHECK(act.tensor("normalizer.actions.min", {8, 7}).ok());
  CHECK(act.tensor("normalizer.actions.max", {8, 7}).ok());
  CHECK(act.tensor("normalizer.robot0_eef_pos.min", {1, 3}).ok());
  CHECK(act.tensor("normalizer.robot0_gripper_qpos.max", {1, 2}).ok());
  // Unused CLIP layers and BN step counters are dropped; layer1 is kept.
  CHECK_FALSE(act.contains("encoder.backbone.layer2.0.conv1.weight"));
  CHECK_FALSE(act.contains("encoder.backbone.attnpool.c_proj.weight"));
  CHECK_FALSE(act.contains("encoder.backbone.bn1.num_batches_tracked"));
  CHECK(act.contains("encoder.backbone.layer1.2.bn3.running_var"));

  auto dp = open_store("roundtrip_dp_mimicgen_ema.safetensors");
  CHECK(dp.config().string("weights").value() == "ema");
  CHECK(dp.config().object("head").value().string("type").value() == "diffusion_policy");
  // DP's duplicate encoder copy is dropped; its own networks.* tensors stay.
  CHECK_FALSE(dp.contains("networks.encoder.pointcloud_extractor.queries"));
  CHECK(dp.contains("encoder.pointcloud_extractor.queries"));
  CHECK(dp.contains("networks.obs_proj.weight"));
}
