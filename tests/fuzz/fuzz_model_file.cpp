// SPDX-License-Identifier: MIT
// libFuzzer target: arbitrary bytes as a model file → WeightStore::from → the encoder's small
// modules (TaskEncoder, MLPProj, AttentionExtractor, LangProj), the whole encoder's load, the
// Normalizer and the head the config names (ACT, BAKU or Diffusion Policy), each loaded by its
// configuration, then, for each one that loads at a small size, one forward pass on a finite input.
// Invariants beyond "no crash, no UB": a missing, misshaped or wrong-dtype tensor is a load
// error with a message (never a partially built module); forward() of a loaded module returns
// ok or a documented status, and its output is finite either way (NaN/inf weights give
// non_finite_input with zeros). A head's forward returns ok or its documented non-finite status
// with zeros; BAKU's actions lie in [-1, 1]; DP's lie within ±clip_sample_range when the last
// DDIM step returns the clipped x0.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <type_traits>
#include <variant>
#include <vector>

#include "adapt3r/compute/workspace.hpp"
#include "adapt3r/core/status.hpp"
#include "adapt3r/encoder/adapt3r_encoder.hpp"
#include "adapt3r/encoder/attention_extractor.hpp"
#include "adapt3r/encoder/lang_proj.hpp"
#include "adapt3r/encoder/mlp_proj.hpp"
#include "adapt3r/encoder/proprio_normalizer.hpp"
#include "adapt3r/encoder/task_encoder.hpp"
#include "adapt3r/heads/act.hpp"
#include "adapt3r/heads/baku.hpp"
#include "adapt3r/heads/diffusion_policy.hpp"
#include "adapt3r/io/safetensors.hpp"
#include "adapt3r/model/weight_store.hpp"
#include "adapt3r/policy/action_normalizer.hpp"
#include "adapt3r/policy/policy.hpp"
#include "adapt3r/policy/policy_config.hpp"
#include "fuzz_support.hpp"

using namespace adapt3r;
using adapt3r_fuzz::all_finite;
using adapt3r_fuzz::require;
using Index = std::ptrdiff_t;

namespace {

// Forward passes are run only below this many multiply-adds, so one input stays fast.
constexpr double kMaxForwardWork = 4e6;

void require_load_error(const Error& e) {
  const bool expected =
      e.code == ErrorCode::tensor_not_found || e.code == ErrorCode::shape_mismatch ||
      e.code == ErrorCode::dtype_mismatch || e.code == ErrorCode::invalid_config ||
      e.code == ErrorCode::unsupported || e.code == ErrorCode::invalid_argument;
  adapt3r_fuzz::trace("load error", e.message);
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
    if (static_cast<double>(c.input_dim) * static_cast<double>(c.embed_dim) > kMaxForwardWork)
      return;
    const std::vector<float> x(static_cast<std::size_t>(c.input_dim), 0.25f);
    const std::size_t bytes = te.value().workspace_size().bytes();
    auto buf = workspace_for(bytes);
    const Status s = te.value().forward(x.data(), out.data(), buf.memory());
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
  if (c.type == encoder::TaskInput::vector)
    require(all_finite(out.data(), out.size()), "TaskEncoder output finite");
}

void run_mlp_proj(model::WeightStore& ws, const model::ConfigReader& enc) {
  auto cfg = encoder::MLPProjConfig::read(enc);
  if (!cfg) return;
  auto mp = encoder::MLPProj<float>::load(ws, cfg.value());
  if (!mp) return require_load_error(mp.error());
  const auto& c = mp.value().config();
  const double work = static_cast<double>(c.input_size + c.output_size) *
                      static_cast<double>(c.hidden_size + c.output_size) *
                      static_cast<double>(c.num_layers);
  if (work > kMaxForwardWork) return;
  const Index rows = 2;
  const std::vector<float> x(static_cast<std::size_t>(rows * c.input_size), -0.5f);
  std::vector<float> y(static_cast<std::size_t>(rows * c.output_size));
  const std::size_t bytes = mp.value().workspace_size(rows).bytes();
  auto buf = workspace_for(bytes);
  const Status s = mp.value().forward(x.data(), rows, y.data(), buf.memory());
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
  const double work =
      static_cast<double>(M) * static_cast<double>(c.in_channels + 4 * c.hidden_dim) *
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
  const Status s =
      ex.value().forward(x.data(), M, mask, out.data(), buf.memory(), nullptr, attn.data());
  require(status_ok_or_nonfinite(s), "AttentionExtractor::forward status");
  require(all_finite(out.data(), out.size()), "AttentionExtractor output finite");
  const Status masked = ex.value().forward(x.data(), M, none, out.data(), buf.memory());
  require(masked == Status::fully_masked || masked == Status::non_finite_input,
          "AttentionExtractor::forward with every point masked is fully_masked");
  require(all_finite(out.data(), out.size()), "AttentionExtractor fully-masked output finite");
}

void run_lang_proj(model::WeightStore& ws, const model::ConfigReader& enc) {
  auto lp = encoder::LangProj<float>::load(ws, enc);
  if (!lp) return require_load_error(lp.error());
  const auto& p = lp.value();
  if (static_cast<double>(p.in_features()) * static_cast<double>(p.out_features()) >
      kMaxForwardWork)
    return;
  const std::vector<float> t(static_cast<std::size_t>(p.in_features()), 0.5f);
  std::vector<float> out(static_cast<std::size_t>(p.out_features()));
  const std::size_t bytes = p.workspace_size().bytes();
  auto buf = workspace_for(bytes);
  const Status s = p.forward(t.data(), out.data(), buf.memory());
  require(status_ok_or_nonfinite(s), "LangProj::forward status");
  require(all_finite(out.data(), out.size()), "LangProj output finite");
}

// The normalizer of the encoder's lowdim keys and the actions (model/normalizer.hpp): limits
// that load map a finite input to a finite output, or report non_finite_output with zeros when a
// finite input far outside them overflows.
void require_mapped(Status s, const std::vector<float>& out, const char* what) {
  require(s == Status::ok || s == Status::non_finite_output, what);
  require(all_finite(out.data(), out.size()), "normalizer output finite");
  if (s != Status::ok)
    for (float v : out) require(v == 0.0f, "normalizer output zero after non_finite_output");
}

void run_normalizer(model::WeightStore& ws) {
  auto enc = encoder::EncoderConfig::read(ws.config());
  auto pol = policy::PolicyConfig::read(ws.config());
  if (!enc || !pol) return;
  const auto& lowdim = enc.value().lowdim;
  const std::ptrdiff_t C = pol.value().chunk_size, A = pol.value().action_dim;
  if (static_cast<double>(C) * static_cast<double>(A) > kMaxForwardWork) return;
  auto low = encoder::ProprioNormalizer<float>::load(ws, ws.config(), lowdim);
  if (!low) return require_load_error(low.error());
  auto act = policy::ActionNormalizer<float>::load(ws, ws.config(), C, A);
  if (!act) return require_load_error(act.error());
  // In range, and far outside it (which may overflow against narrow limits).
  for (const float x : {0.5f, -3e38f}) {
    for (std::size_t k = 0; k < lowdim.size(); ++k) {
      if (static_cast<double>(lowdim[k].second) > kMaxForwardWork) continue;
      const std::vector<float> raw(static_cast<std::size_t>(lowdim[k].second), x);
      std::vector<float> out(raw.size(), 7.0f);
      const Status s =
          low.value().normalize(k, Span<const float>(raw.data(), raw.size()), out.data());
      require_mapped(s, out, "ProprioNormalizer::normalize status");
    }
    const std::vector<float> y(static_cast<std::size_t>(C * A), x);
    std::vector<float> actions(y.size(), 7.0f);
    require_mapped(act.value().unnormalize(y.data(), actions.data()), actions,
                   "ActionNormalizer::unnormalize status");
  }
  std::vector<float> y(static_cast<std::size_t>(C * A), 0.0f), actions(y.size());
  y[0] = std::numeric_limits<float>::quiet_NaN();
  require(act.value().unnormalize(y.data(), actions.data()) == Status::non_finite_input,
          "ActionNormalizer::unnormalize(NaN) is non_finite_input");
}

// Finite inputs of three widths for a head, a ramp so no two tokens are equal.
struct Tokens {
  std::vector<float> perception, lowdim, task;
  Tokens(Index p, Index l, Index t)
      : perception(ramp(p, 0.25f)), lowdim(ramp(l, -0.5f)), task(ramp(t, 0.125f)) {}
  [[nodiscard]] heads::HeadInputs<float> inputs() const {
    return {perception.data(), lowdim.data(), task.data()};
  }
  static std::vector<float> ramp(Index n, float start) {
    std::vector<float> v(static_cast<std::size_t>(n));
    for (std::size_t i = 0; i < v.size(); ++i) v[i] = start + static_cast<float>(i % 5) * 0.125f;
    return v;
  }
};

bool all_zero(const std::vector<float>& v) {
  for (float x : v)
    if (x != 0.0f) return false;
  return true;
}

// ACT and BAKU share the contract: ok, or non_finite_output with zeros for finite inputs (NaN/inf
// weights); non_finite_input with zeros when a token holds NaN.
template <class Head>
void run_transformer_head(const Head& h, const char* name) {
  if (h.flops() > 2 * kMaxForwardWork) return;
  const Index D = h.token_dim();
  const Tokens tok(D, D, D);
  std::vector<float> actions(static_cast<std::size_t>(h.chunk_size() * h.action_dim()), 7.0f);
  auto buf = workspace_for(h.workspace_size(1).bytes());
  const Status s = h.forward(tok.inputs(), actions.data(), buf.memory());
  require(s == Status::ok || s == Status::non_finite_output, name);
  require(all_finite(actions.data(), actions.size()), "head actions finite");
  if (s != Status::ok) require(all_zero(actions), "head actions zero after non_finite_output");
  if constexpr (std::is_same_v<Head, heads::BakuHead<float>>)
    for (float a : actions) require(a >= -1.0f && a <= 1.0f, "BAKU actions in [-1, 1]");
  Tokens bad(D, D, D);
  bad.lowdim[0] = std::numeric_limits<float>::quiet_NaN();
  const Status n = h.forward(bad.inputs(), actions.data(), buf.memory());
  require(n == Status::non_finite_input && all_zero(actions),
          "head NaN input gives non_finite_input and zeros");
}

void run_dp(const heads::DiffusionPolicyHead<float>& h) {
  // A few denoising steps of a small UNet only: each step is a whole UNet pass.
  const double steps = static_cast<double>(h.scheduler().num_steps());
  if (steps > 32 || h.flops_per_step() * steps > 2 * kMaxForwardWork) return;
  const Tokens tok(h.perception_dim(), h.lowdim_dim(), h.task_dim());
  const auto n = static_cast<std::size_t>(h.chunk_size() * h.action_dim());
  std::vector<float> noise(n), actions(n, 7.0f);
  for (std::size_t i = 0; i < n; ++i) noise[i] = static_cast<float>(i % 7) * 0.5f - 1.5f;
  auto buf = workspace_for(h.workspace_size(1).bytes());
  heads::HeadInputs<float> in = tok.inputs();
  in.noise = Span<const float>(noise.data(), n);
  const Status s = h.forward(in, actions.data(), buf.memory());
  require(s == Status::ok || s == Status::non_finite_input, "DP forward status");
  require(all_finite(actions.data(), n), "DP actions finite");
  if (s != Status::ok) require(all_zero(actions), "DP actions zero when not ok");
  // The last step returns √ᾱ_prev·clip(x0) + √(1−ᾱ_prev)·ε; with ᾱ_prev = 1 that is the clipped x0.
  const heads::DdimConfig& c = h.scheduler().config();
  const auto t = h.scheduler().timesteps();
  const int ratio = c.num_train_timesteps / c.num_inference_steps;
  if (s == Status::ok && c.clip_sample && c.set_alpha_to_one && t[t.size() - 1] - ratio < 0) {
    const auto r = static_cast<float>(c.clip_sample_range);
    for (float a : actions) require(a >= -r && a <= r, "DP actions within clip_sample_range");
  }
  in.noise = Span<const float>(noise.data(), n - 1);
  const Status wrong = h.forward(in, actions.data(), buf.memory());
  require(wrong == Status::invalid_argument, "DP forward with short noise is invalid_argument");
}

// The head `head.type` names, loaded from the file's tensors through the policy's dispatch.
void run_head(model::WeightStore& ws) {
  auto head = ws.config().object("head");
  if (!head) return;
  auto type = head.value().choice("type", policy::detail::head_types<float>());
  if (!type) return;
  policy::AnyHead<float> h;
  if (auto r = policy::detail::load_head<float>(h, type.value(), ws, head.value(), {}); !r)
    return require_load_error(r.error());
  adapt3r_fuzz::trace("loaded", type.value());
  std::visit(
      [](const auto& loaded) {
        using Head = std::decay_t<decltype(loaded)>;
        if constexpr (std::is_same_v<Head, heads::DiffusionPolicyHead<float>>)
          run_dp(loaded);
        else
          run_transformer_head(loaded, "head forward status");
      },
      h);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const Span<const std::byte> bytes(reinterpret_cast<const std::byte*>(data), size);
  auto st = io::Safetensors::parse(bytes);
  if (!st) return 0;  // the container itself: fuzz_safetensors' job
  auto ws = model::WeightStore::from(std::move(st).value());
  if (!ws) return require_load_error(ws.error()), 0;
  // Head-only files (no encoder section) still exercise the head and the normalizer.
  if (auto enc = ws.value().config().object("encoder"); enc) {
    run_task_encoder(ws.value(), enc.value());
    run_mlp_proj(ws.value(), enc.value());
    run_extractor(ws.value(), enc.value());
    run_lang_proj(ws.value(), enc.value());
    // The whole encoder's load: the crop boxes, the backbone's BatchNorm folds, the normalizer.
    if (auto e = encoder::Adapt3REncoder<float>::load(ws.value()); !e)
      require_load_error(e.error());
  } else {
    require_load_error(enc.error());
  }
  run_normalizer(ws.value());
  run_head(ws.value());
  if (auto used = ws.value().check_all_used(); !used)
    require(used.error().code == ErrorCode::unexpected_tensor,
            "check_all_used reports unexpected_tensor");
  return 0;
}
