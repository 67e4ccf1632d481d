// SPDX-License-Identifier: MIT
// Bad model files give named errors at load; data problems give a Status and finite outputs.
#include <doctest/doctest.h>

#include <cmath>
#include <limits>
#include <string>
#include <thread>
#include <vector>

#include "adapt3r/compute/workspace.hpp"
#include "adapt3r/encoder/attention_extractor.hpp"
#include "adapt3r/encoder/lang_proj.hpp"
#include "adapt3r/encoder/mlp_proj.hpp"
#include "adapt3r/encoder/task_encoder.hpp"
#include "encoder_test_support.hpp"
#include "support/reduced.hpp"

using namespace adapt3r;
using namespace encoder_test;
using encoder::AttentionExtractor;
using encoder::AttentionExtractorConfig;

namespace {
const char* const kGood = "roundtrip_act_libero.safetensors";
const char* const kPrefix = "encoder.pointcloud_extractor.";

// Loads the extractor of an edited copy of kGood; returns the error (or ok).
Result<AttentionExtractor<float>> load_edited(const Edit& edit) {
  std::vector<std::byte> storage;
  ADAPT3R_TRY(auto ws, edited_store(kGood, edit, storage));
  ADAPT3R_TRY(auto enc, ws.config().object("encoder"));
  ADAPT3R_TRY(auto cfg, AttentionExtractorConfig::read(enc));
  return AttentionExtractor<float>::load(ws, cfg);
}

void check_error(const Result<AttentionExtractor<float>>& r, ErrorCode code,
                 const std::vector<std::string>& words) {
  REQUIRE_FALSE(r.ok());
  CAPTURE(r.error().what());
  CHECK(r.error().code == code);
  for (const auto& w : words)
    CHECK_MESSAGE(r.error().message.find(w) != std::string::npos, "missing '" << w << "'");
}
}  // namespace

TEST_CASE("the unedited round-trip file loads (the edits below are what breaks it)") {
  CHECK(load_edited(Edit{}).ok());
}

TEST_CASE("a missing tensor is tensor_not_found naming it and its expected shape") {
  Edit e;
  e.drop = {std::string(kPrefix) + "queries"};
  check_error(load_edited(e), ErrorCode::tensor_not_found,
              {"encoder.pointcloud_extractor.queries", "[2, 32]"});
}

TEST_CASE("a misshaped tensor is shape_mismatch naming it with expected and actual shape") {
  Edit e;
  e.replace_f32[std::string(kPrefix) + "V_mlp.6.weight"] = {{32, 31},
                                                            std::vector<float>(32 * 31, 0.f)};
  check_error(load_edited(e), ErrorCode::shape_mismatch,
              {"V_mlp.6.weight", "[32, 32]", "[32, 31]"});
}

TEST_CASE("an integer tensor where weights are expected is dtype_mismatch naming it") {
  Edit e;
  e.replace_i64[std::string(kPrefix) + "K_mlp.3.bias"] = {{32}, std::vector<std::int64_t>(32, 1)};
  check_error(load_edited(e), ErrorCode::dtype_mismatch, {"K_mlp.3.bias", "I64"});
}

TEST_CASE(
    "metadata that does not match the tensors is shape_mismatch on the first disagreeing tensor") {
  Edit e;
  e.config_from = R"("extractor":{"hidden_dim":32,"num_heads":2)";
  e.config_to = R"("extractor":{"hidden_dim":48,"num_heads":2)";
  check_error(load_edited(e), ErrorCode::shape_mismatch, {"queries", "[2, 48]", "[2, 32]"});
  Edit lowdim;  // a lowdim key the checkpoint was not trained with: the input width disagrees
  lowdim.config_from = R"({"key":"robot0_gripper_qpos","dim":2})";
  lowdim.config_to = R"({"key":"robot0_gripper_qpos","dim":3})";
  std::vector<std::byte> storage;
  auto ws = edited_store(kGood, lowdim, storage);
  REQUIRE(ws.ok());
  auto cfg = encoder::MLPProjConfig::read(ws.value().config().object("encoder").value());
  REQUIRE(cfg.ok());
  auto mlp = encoder::MLPProj<float>::load(ws.value(), cfg.value());
  REQUIRE_FALSE(mlp.ok());
  CHECK(mlp.error().code == ErrorCode::shape_mismatch);
  CHECK(mlp.error().message.find("encoder.lowdim_encoder.projection.0.weight") !=
        std::string::npos);
}

TEST_CASE("unsupported or malformed configurations are invalid_config naming the field") {
  Edit norm;
  norm.config_from = R"("final_norm":"layernorm")";
  norm.config_to = R"("final_norm":"batchnorm")";
  check_error(load_edited(norm), ErrorCode::invalid_config, {"encoder.extractor.final_norm"});
  Edit heads;
  heads.config_from = R"("num_heads":2)";
  heads.config_to = R"("num_heads":3)";
  check_error(load_edited(heads), ErrorCode::invalid_config,
              {"encoder.extractor.num_heads", "divide"});
  Edit missing;
  missing.config_from = R"("use_layernorm":true,)";
  missing.config_to = "";
  check_error(load_edited(missing), ErrorCode::invalid_config, {"encoder.extractor.use_layernorm"});
  Edit proj;
  proj.config_from = R"("xyz_proj_type":"nerf")";
  proj.config_to = R"("xyz_proj_type":"fourier")";
  check_error(load_edited(proj), ErrorCode::invalid_config, {"encoder.xyz_proj_type"});
}

TEST_CASE("a tensor no part asked for is reported by check_all_used") {
  Edit e;
  e.replace_f32[std::string(kPrefix) + "extra_scale"] = {{1}, {1.f}};
  std::vector<std::byte> storage;
  auto ws = edited_store(kGood, e, storage);
  REQUIRE(ws.ok());
  auto cfg = AttentionExtractorConfig::read(ws.value().config().object("encoder").value());
  REQUIRE(cfg.ok());
  REQUIRE(AttentionExtractor<float>::load(ws.value(), cfg.value()).ok());
  ws.value().ignore_prefix("encoder.backbone.");
  auto r = ws.value().check_all_used();
  REQUIRE_FALSE(r.ok());
  CHECK(r.error().code == ErrorCode::unexpected_tensor);
}

TEST_CASE("a file without the format metadata is rejected before any tensor is read") {
  auto ws = model::WeightStore::open(data_path("pooling_reference_size.safetensors"));
  REQUIRE_FALSE(ws.ok());
  CHECK(ws.error().code == ErrorCode::invalid_config);
  CHECK(ws.error().message.find("adapt3r.format_version") != std::string::npos);
}

// ------------------------------------------------------------------------------- statuses
TEST_CASE_TEMPLATE("NaN in the points gives non_finite_input and a zero output, never NaN", Scalar,
                   float, double) {
  auto ws = open_store("pooling_layernorm.safetensors");
  auto cfg = AttentionExtractorConfig::read(ws.config().object("encoder").value()).value();
  auto ex = AttentionExtractor<Scalar>::load(ws, cfg);
  REQUIRE(ex.ok());
  const std::ptrdiff_t M = 10;
  std::vector<Scalar> x(static_cast<std::size_t>(M * cfg.in_channels), Scalar(0.5));
  x[3 * static_cast<std::size_t>(cfg.in_channels) + 1] = std::numeric_limits<Scalar>::quiet_NaN();
  auto mem = Workspace::create(ex.value().workspace_size(M).bytes());
  REQUIRE(mem.ok());
  std::vector<Scalar> y(static_cast<std::size_t>(cfg.out_channels), Scalar(7));
  // Even a masked NaN point reaches the output through 0·NaN in the value sum, as in PyTorch.
  auto mask = std::make_unique<bool[]>(M);
  for (std::size_t i = 0; i < static_cast<std::size_t>(M); ++i) mask[i] = i != 3;
  CHECK(ex.value().forward(x.data(), M, mask.get(), y.data(), mem.value().memory()) ==
        Status::non_finite_input);
  for (Scalar v : y) CHECK(v == Scalar(0));
}

TEST_CASE_TEMPLATE("an all-masked cloud gives fully_masked, zero attention and final_projection(0)",
                   Scalar, float, double) {
  auto ws = open_store("pooling_heads8_final_ln.safetensors");
  auto cfg = AttentionExtractorConfig::read(ws.config().object("encoder").value()).value();
  auto ex = AttentionExtractor<Scalar>::load(ws, cfg);
  REQUIRE(ex.ok());
  // Oracle: O = 0, so out = LayerNorm(final_projection.0.bias) with final_projection.1's affine.
  const auto b =
      ws.load_vector<double>("encoder.pointcloud_extractor.final_projection.0.bias", {16}).value();
  const auto g =
      ws.load_vector<double>("encoder.pointcloud_extractor.final_projection.1.weight", {16})
          .value();
  const auto be =
      ws.load_vector<double>("encoder.pointcloud_extractor.final_projection.1.bias", {16}).value();
  double mean = 0, var = 0;
  for (double v : b) mean += v / 16;
  for (double v : b) var += (v - mean) * (v - mean) / 16;
  const std::ptrdiff_t M = 5;
  std::vector<Scalar> x(static_cast<std::size_t>(M * cfg.in_channels), Scalar(1));
  auto mask = std::make_unique<bool[]>(M);
  for (std::size_t i = 0; i < static_cast<std::size_t>(M); ++i) mask[i] = false;
  auto mem = Workspace::create(ex.value().workspace_size(M).bytes());
  REQUIRE(mem.ok());
  std::vector<Scalar> y(16), attn(static_cast<std::size_t>(8 * M), Scalar(9));
  CHECK(ex.value().forward(x.data(), M, mask.get(), y.data(), mem.value().memory(), nullptr,
                           attn.data()) == Status::fully_masked);
  for (Scalar a : attn) CHECK(a == Scalar(0));
  for (std::size_t i = 0; i < 16; ++i) {
    const double expect = (b[i] - mean) / std::sqrt(var + 1e-5) * g[i] + be[i];
    CHECK(static_cast<double>(y[i]) == doctest::Approx(expect).epsilon(1e-5));
  }
  // Zero points behave as all masked.
  CHECK(ex.value().forward(x.data(), 0, nullptr, y.data(), mem.value().memory()) ==
        Status::fully_masked);
  for (Scalar v : y) CHECK(std::isfinite(v));
}

TEST_CASE(
    "attention weights are a distribution over the kept points and exactly 0 on masked ones") {
  auto ws = open_store("pooling_layernorm.safetensors");
  auto cfg = AttentionExtractorConfig::read(ws.config().object("encoder").value()).value();
  auto ex = AttentionExtractor<double>::load(ws, cfg);
  REQUIRE(ex.ok());
  const auto M = static_cast<std::ptrdiff_t>(ws.file().find("x")->shape[0]);
  auto x = ws.load_vector<double>(
                 "x", {static_cast<std::uint64_t>(M), static_cast<std::uint64_t>(cfg.in_channels)})
               .value();
  auto mask = load_mask(ws.file(), "mask");
  auto mem = Workspace::create(ex.value().workspace_size(M).bytes());
  REQUIRE(mem.ok());
  std::vector<double> y(static_cast<std::size_t>(cfg.out_channels)),
      attn(static_cast<std::size_t>(cfg.num_heads * M));
  REQUIRE(ex.value().forward(x.data(), M, mask.get(), y.data(), mem.value().memory(), nullptr,
                             attn.data()) == Status::ok);
  for (std::ptrdiff_t q = 0; q < cfg.num_heads; ++q) {
    double sum = 0;
    for (std::ptrdiff_t m = 0; m < M; ++m) {
      const double p = attn[static_cast<std::size_t>(q * M + m)];
      if (!mask[static_cast<std::size_t>(m)]) CHECK(p == 0.0);
      CHECK(p >= 0.0);
      sum += p;
    }
    CHECK(sum == doctest::Approx(1.0).epsilon(1e-12));
  }
}

TEST_CASE("the task encoder reports a task id outside its table and writes zeros") {
  auto ws = open_store("roundtrip_dp_mimicgen_ema.safetensors");
  auto cfg = encoder::TaskEncoderConfig::read(ws.config().object("encoder").value());
  REQUIRE(cfg.ok());
  CHECK(cfg.value().type == encoder::TaskInput::onehot);
  CHECK(cfg.value().n_tasks == 1);
  auto t = encoder::TaskEncoder<float>::load(ws, cfg.value());
  REQUIRE(t.ok());
  std::vector<float> out(static_cast<std::size_t>(cfg.value().embed_dim), 3.f);
  CHECK(t.value().forward(std::int64_t{1}, out.data()) == Status::task_id_out_of_range);
  for (float v : out) CHECK(v == 0.f);
  CHECK(t.value().forward(std::int64_t{-1}, out.data()) == Status::task_id_out_of_range);
  // A one-hot model given a text feature: the caller mixed up the inputs.
  std::vector<float> emb(512, 1.f);
  CHECK(t.value().forward(emb.data(), out.data(), Span<std::byte>()) == Status::invalid_argument);
}

TEST_CASE("lang_proj is the identity, with no tensors, when lang_embed_dim equals hidden_dim") {
  auto ws = open_store("roundtrip_dp_mimicgen_ema.safetensors");
  auto lp = encoder::LangProj<float>::load(ws, ws.config().object("encoder").value());
  REQUIRE(lp.ok());
  CHECK(lp.value().is_identity());
  CHECK_FALSE(ws.contains("encoder.lang_proj.weight"));
  std::vector<float> t(24), out(24);
  for (std::size_t i = 0; i < t.size(); ++i) t[i] = static_cast<float>(i) * 0.25f - 1.f;
  CHECK(lp.value().forward(t.data(), out.data(), Span<std::byte>()) == Status::ok);
  CHECK(out == t);
}

TEST_CASE(
    "one loaded extractor serves two threads at once, each with its own workspace, bit for bit") {
  std::vector<std::byte> storage;
  auto ws = reference_size_store(storage);
  auto cfg = AttentionExtractorConfig::read(ws.config().object("encoder").value());
  REQUIRE(cfg.ok());
  auto loaded = AttentionExtractor<float>::load(ws, cfg.value());
  REQUIRE(loaded.ok());
  const AttentionExtractor<float>& ex = loaded.value();
  const auto x = reference_size_input();
  const auto mask = reference_size_mask();
  auto run = [&](std::vector<float>& y, Status& s) {
    auto mem = Workspace::create(ex.workspace_size(512).bytes());
    if (!mem) return;
    for (int i = 0; i < (adapt3r::test::kReduced ? 1 : 5); ++i)
      s = ex.forward(x.data(), 512, mask.get(), y.data(), mem.value().memory());
  };
  std::vector<float> serial(256), a(256), b(256);
  Status ss = Status::invalid_argument, sa = ss, sb = ss;
  run(serial, ss);
  std::thread ta([&] { run(a, sa); });
  std::thread tb([&] { run(b, sb); });
  ta.join();
  tb.join();
  CHECK(ss == Status::ok);
  CHECK(sa == Status::ok);
  CHECK(sb == Status::ok);
  CHECK(a == serial);
  CHECK(b == serial);
}
