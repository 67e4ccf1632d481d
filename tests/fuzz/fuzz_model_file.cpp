// SPDX-License-Identifier: MIT
// libFuzzer target: arbitrary bytes as a model file → WeightStore::from → the encoder's small
// modules (TaskEncoder, MLPProj, AttentionExtractor, LangProj) loaded by their configuration,
// then, for each module that loads, one forward pass on a finite input.
// Invariants beyond "no crash, no UB": a missing, misshaped or wrong-dtype tensor is a load
// error with a message (never a partially built module); forward() of a loaded module returns
// ok or a documented status, and its output is finite either way (NaN/inf weights give
// non_finite_input with zeros).
#include <cstddef>
#include <cstdint>
#include <vector>

#include "adapt3r/compute/workspace.hpp"
#include "adapt3r/core/status.hpp"
#include "adapt3r/encoder/adapt3r_encoder.hpp"
#include "adapt3r/encoder/attention_extractor.hpp"
#include "adapt3r/encoder/lang_proj.hpp"
#include "adapt3r/encoder/mlp_proj.hpp"
#include "adapt3r/encoder/task_encoder.hpp"
#include "adapt3r/io/safetensors.hpp"
#include "adapt3r/model/normalizer.hpp"
#include "adapt3r/model/weight_store.hpp"
#include "fuzz_support.hpp"

using namespace adapt3r;
using adapt3r_fuzz::all_finite;
using adapt3r_fuzz::require;
using Index = std::ptrdiff_t;

namespace {

// Forward passes are run only below this many multiply-adds, so one input stays fast.
constexpr double kMaxForwardWork = 4e6;

void require_load_error(const Error& e) {
  const bool expected = e.code == ErrorCode::tensor_not_found || e.code == ErrorCode::shape_mismatch ||
                        e.code == ErrorCode::dtype_mismatch || e.code == ErrorCode::invalid_config ||
                        e.code == ErrorCode::unsupported || e.code == ErrorCode::invalid_argument;
  require(expected, "load error has a model-loading code");
  require(!e.message.empty(), "load error has a message");
}

bool status_ok_or_nonfinite(Status s) { return s == Status::ok || s == Status::non_finite_input; }

Workspace workspace_for(std::size_t bytes) {
  auto w = Workspace::create(bytes);
  require(w.ok(), "workspace allocation");
  return std::move(w).value();
}

void run_task_encoder(model::WeightStore& ws, const model::ConfigReader& enc) {
  auto cfg = encoder::TaskEncoderConfig::read(enc);
  if (!cfg) return;
  auto te = encoder::TaskEncoder<float>::load(ws, cfg.value());
  if (!te) return require_load_error(te.error());
  const auto& c = te.value().config();
  std::vector<float> out(static_cast<std::size_t>(c.embed_dim));
  if (c.type == encoder::TaskInput::vector) {
    if (static_cast<double>(c.input_dim) * static_cast<double>(c.embed_dim) > kMaxForwardWork) return;
    const std::vector<float> x(static_cast<std::size_t>(c.input_dim), 0.25f);
    const std::size_t bytes = te.value().workspace_size().bytes();
    auto buf = workspace_for(bytes);
    const Status s = te.value().forward(x.data(), out.data(), buf.bytes());
    require(status_ok_or_nonfinite(s), "TaskEncoder::forward status");
  } else {
    const Status in = te.value().forward(std::int64_t{0}, out.data());
    require(status_ok_or_nonfinite(in), "TaskEncoder::forward(id 0) status");
    const Status past = te.value().forward(static_cast<std::int64_t>(c.n_tasks), out.data());
    require(past == Status::task_id_out_of_range, "TaskEncoder::forward(n_tasks) is out of range");
    const Status negative = te.value().forward(std::int64_t{-1}, out.data());
    require(negative == Status::task_id_out_of_range, "TaskEncoder::forward(-1) is out of range");
  }
  // The Embedding row is a weight copied as is: only the Linear path promises finite output.
  if (c.type == encoder::TaskInput::vector) require(all_finite(out.data(), out.size()), "TaskEncoder output finite");
}

void run_mlp_proj(model::WeightStore& ws, const model::ConfigReader& enc) {
  auto cfg = encoder::MLPProjConfig::read(enc);
  if (!cfg) return;
  auto mp = encoder::MLPProj<float>::load(ws, cfg.value());
  if (!mp) return require_load_error(mp.error());
  const auto& c = mp.value().config();
  const double work = static_cast<double>(c.input_size + c.output_size) * static_cast<double>(c.hidden_size + c.output_size) *
                      static_cast<double>(c.num_layers);
  if (work > kMaxForwardWork) return;
  const Index rows = 2;
  const std::vector<float> x(static_cast<std::size_t>(rows * c.input_size), -0.5f);
  std::vector<float> y(static_cast<std::size_t>(rows * c.output_size));
  const std::size_t bytes = mp.value().workspace_size(rows).bytes();
  auto buf = workspace_for(bytes);
  const Status s = mp.value().forward(x.data(), rows, y.data(), buf.bytes());
  require(status_ok_or_nonfinite(s), "MLPProj::forward status");
  require(all_finite(y.data(), y.size()), "MLPProj output finite");
}

void run_extractor(model::WeightStore& ws, const model::ConfigReader& enc) {
  auto cfg = encoder::AttentionExtractorConfig::read(enc);
  if (!cfg) return;
  auto ex = encoder::AttentionExtractor<float>::load(ws, cfg.value());
  if (!ex) return require_load_error(ex.error());
  const auto& c = ex.value().config();
  const Index M = 3;
  const double work = static_cast<double>(M) * static_cast<double>(c.in_channels + 4 * c.hidden_dim) *
                          static_cast<double>(2 * c.hidden_dim) +
                      static_cast<double>(c.num_heads * c.hidden_dim) * static_cast<double>(c.out_channels);
  if (work > kMaxForwardWork) return;
  std::vector<float> x(static_cast<std::size_t>(M * c.in_channels));
  for (std::size_t i = 0; i < x.size(); ++i) x[i] = static_cast<float>(i % 7) * 0.125f - 0.375f;
  const bool mask[M] = {true, false, true};
  const bool none[M] = {false, false, false};
  std::vector<float> out(static_cast<std::size_t>(c.out_channels));
  std::vector<float> attn(static_cast<std::size_t>(c.num_heads * M));
  const std::size_t bytes = ex.value().workspace_size(M).bytes();
  auto buf = workspace_for(bytes);
  const Status s = ex.value().forward(x.data(), M, mask, out.data(), buf.bytes(), nullptr, attn.data());
  require(status_ok_or_nonfinite(s), "AttentionExtractor::forward status");
  require(all_finite(out.data(), out.size()), "AttentionExtractor output finite");
  const Status masked = ex.value().forward(x.data(), M, none, out.data(), buf.bytes());
  require(masked == Status::fully_masked || masked == Status::non_finite_input,
          "AttentionExtractor::forward with every point masked is fully_masked");
  require(all_finite(out.data(), out.size()), "AttentionExtractor fully-masked output finite");
}

void run_lang_proj(model::WeightStore& ws, const model::ConfigReader& enc) {
  auto lp = encoder::LangProj<float>::load(ws, enc);
  if (!lp) return require_load_error(lp.error());
  const auto& p = lp.value();
  if (static_cast<double>(p.in_features()) * static_cast<double>(p.out_features()) > kMaxForwardWork) return;
  const std::vector<float> t(static_cast<std::size_t>(p.in_features()), 0.5f);
  std::vector<float> out(static_cast<std::size_t>(p.out_features()));
  const std::size_t bytes = p.workspace_size().bytes();
  auto buf = workspace_for(bytes);
  const Status s = p.forward(t.data(), out.data(), buf.bytes());
  require(status_ok_or_nonfinite(s), "LangProj::forward status");
  require(all_finite(out.data(), out.size()), "LangProj output finite");
}

// The normalizer of the encoder's lowdim keys and the actions (model/normalizer.hpp): limits
// that load must normalise a finite input to a finite output.
void run_normalizer(model::WeightStore& ws) {
  auto cfg = encoder::EncoderConfig::read(ws.config());
  if (!cfg) return;
  const auto& c = cfg.value();
  if (static_cast<double>(c.chunk_size) * static_cast<double>(c.action_dim) > kMaxForwardWork) return;
  auto n = model::Normalizer<float>::load(ws, ws.config(), c.lowdim, c.chunk_size, c.action_dim);
  if (!n) return require_load_error(n.error());
  for (std::size_t k = 0; k < c.lowdim.size(); ++k) {
    if (static_cast<double>(c.lowdim[k].second) > kMaxForwardWork) continue;
    const std::vector<float> raw(static_cast<std::size_t>(c.lowdim[k].second), 0.5f);
    std::vector<float> out(raw.size());
    const Status s = n.value().normalize_lowdim(k, Span<const float>(raw.data(), raw.size()), out.data());
    require(s == Status::ok || s == Status::non_finite_input || s == Status::invalid_argument,
            "Normalizer::normalize_lowdim status");
    if (s == Status::ok) require(all_finite(out.data(), out.size()), "normalised lowdim finite");
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const Span<const std::byte> bytes(reinterpret_cast<const std::byte*>(data), size);
  auto st = io::Safetensors::parse(bytes);
  if (!st) return 0;  // the container itself: fuzz_safetensors' job
  auto ws = model::WeightStore::from(std::move(st).value());
  if (!ws) return require_load_error(ws.error()), 0;
  auto enc = ws.value().config().object("encoder");
  if (!enc) return require_load_error(enc.error()), 0;
  run_task_encoder(ws.value(), enc.value());
  run_mlp_proj(ws.value(), enc.value());
  run_extractor(ws.value(), enc.value());
  run_lang_proj(ws.value(), enc.value());
  run_normalizer(ws.value());
  if (auto used = ws.value().check_all_used(); !used)
    require(used.error().code == ErrorCode::unexpected_tensor, "check_all_used reports unexpected_tensor");
  return 0;
}
