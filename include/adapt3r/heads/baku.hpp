// SPDX-License-Identifier: MIT
// BakuHead: BAKU's GPT trunk and deterministic action head (heads.md §3) at inference.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstring>
#include <string>
#include <vector>

#include "adapt3r/compute/thread_pool.hpp"
#include "adapt3r/compute/workspace.hpp"
#include "adapt3r/config.hpp"
#include "adapt3r/core/finite.hpp"
#include "adapt3r/core/index.hpp"
#include "adapt3r/core/result.hpp"
#include "adapt3r/core/span.hpp"
#include "adapt3r/core/status.hpp"
#include "adapt3r/heads/detail/transformer.hpp"
#include "adapt3r/heads/head_inputs.hpp"
#include "adapt3r/model/config_reader.hpp"
#include "adapt3r/model/weight_store.hpp"
#include "adapt3r/nn/activations.hpp"
#include "adapt3r/nn/linear.hpp"
#include "adapt3r/nn/norms.hpp"

namespace adapt3r::heads {

/// The `head` object of adapt3r.config for type "baku" (docs/model_format.md §3.3).
struct BakuConfig {
  std::ptrdiff_t chunk_size = 16;   ///< C
  std::ptrdiff_t action_dim = 7;    ///< A
  std::ptrdiff_t embed_dim = 256;   ///< width of the input tokens and of _action_token (repr_dim)
  std::ptrdiff_t hidden_dim = 256;  ///< GPT width n_embd = its output width
  std::ptrdiff_t n_layer = 8;
  std::ptrdiff_t n_head = 4;
  std::ptrdiff_t block_size = 65;  ///< rows of wpe and of the causal-mask buffers
  std::ptrdiff_t head_hidden_size = 256;
  std::ptrdiff_t head_num_layers = 2;  ///< Linear+ReLU pairs before the output Linear

  [[nodiscard]] static Result<BakuConfig> read(const model::ConfigReader& head) {
    BakuConfig c;
    ADAPT3R_RETURN_IF_ERROR(head.choice("type", {"baku"}));
    ADAPT3R_RETURN_IF_ERROR(model::read_sizes(head, {{"chunk_size", &c.chunk_size},
                                                     {"action_dim", &c.action_dim},
                                                     {"embed_dim", &c.embed_dim},
                                                     {"hidden_dim", &c.hidden_dim},
                                                     {"n_layer", &c.n_layer},
                                                     {"n_head", &c.n_head},
                                                     {"block_size", &c.block_size},
                                                     {"head_hidden_size", &c.head_hidden_size},
                                                     {"head_num_layers", &c.head_num_layers}}));
    ADAPT3R_RETURN_IF_ERROR(
        model::check_divides(head, "n_head", c.n_head, "hidden_dim", c.hidden_dim));
    if (c.block_size < 4)
      return head.invalid("block_size",
                          "must hold the 4 tokens, got " + std::to_string(c.block_size));
    return c;
  }
};

/// BAKU's action decoder at inference (heads.md §3.2-3.3), batch 1, frame_stack 1:
///
///     tokens   u = [task, perception, lowdim, _action_token]                 [4, embed_dim]
///     x        = wte(u) + wpe[0..3]                                           [4, hidden]
///     x        = Block_l(x), l = 0..n_layer-1   (pre-norm, causal, tanh-GELU MLP)
///     r        = lm_head(ln_f(x[3]))            (the readout is the action token, the last row)
///     mu       = tanh(net(r)), net = head_num_layers × (Linear, ReLU), Linear to C·A
///     actions[t·A + d] = clamp(mu[t·A + d], -1, 1)   (time-major: the reshape "(t d)")
///
/// The last block, ln_f and lm_head run on row 3 only (the other rows feed it as keys/values).
/// The identity normaliser means these are raw actions (heads.md §1.2); they always lie in [-1, 1].
///
/// Thread-safety: immutable after load(); forward() is const, one workspace per concurrent call.
template <class Scalar>
class BakuHead {
 public:
  using Index = std::ptrdiff_t;
  static constexpr Index kTokens = 4;  ///< 2 + 2·frame_stack

  BakuHead() = default;

  /// Loads `trunk.*` and `_action_head.*` (policy-level names, heads.md §3.4). Each block's
  /// causal-mask buffer `attn.bias` is checked to be the lower-triangular ones matrix and not kept.
  static constexpr const char* kType = "baku";

  [[nodiscard]] static Result<BakuHead> load(model::WeightStore& ws,
                                             const model::ConfigReader& head,
                                             const HeadLoadOptions& = {}) {
    ADAPT3R_TRY(auto cfg, BakuConfig::read(head));
    const BakuConfig& c = cfg;
    const Index E = c.embed_dim, H = c.hidden_dim;
    const std::string p = "trunk._policy.transformer.";
    BakuHead b;
    b.cfg_ = c;
    ADAPT3R_TRY(b.action_token_,
                ws.load_vector<Scalar>("trunk._action_token", model::tensor_shape(E)));
    ADAPT3R_TRY(b.wte_, model::load_linear<Scalar>(ws, p + "wte.", E, H));
    ADAPT3R_TRY(auto wpe,
                ws.load_vector<Scalar>(p + "wpe.weight", model::tensor_shape(c.block_size, H)));
    b.wpe_.assign(wpe.begin(), wpe.begin() + kTokens * H);
    for (Index l = 0; l < c.n_layer; ++l) {
      const std::string bp = p + "h." + std::to_string(l) + ".";
      ADAPT3R_TRY(auto blk, detail::GptBlock<Scalar>::load(ws, bp, H, c.n_head));
      b.blocks_.push_back(std::move(blk));
      const auto bs = static_cast<std::uint64_t>(c.block_size);
      ADAPT3R_TRY(auto mask, ws.load_vector<Scalar>(bp + "attn.bias", {1, 1, bs, bs}));
      for (Index i = 0; i < c.block_size; ++i)
        for (Index j = 0; j < c.block_size; ++j)
          if (mask[to_size(i * c.block_size + j)] != (j <= i ? Scalar(1) : Scalar(0)))
            return make_error(ErrorCode::invalid_config,
                              "tensor '" + bp +
                                  "attn.bias' is not the causal mask (lower "
                                  "triangle of ones) at [0, 0, " +
                                  std::to_string(i) + ", " + std::to_string(j) + "]");
    }
    ADAPT3R_TRY(b.ln_f_, model::load_layer_norm<Scalar>(ws, p + "ln_f.", H));
    ADAPT3R_TRY(b.lm_head_,
                model::load_linear<Scalar>(ws, "trunk._policy.lm_head.", H, H, model::Bias::no));
    for (Index i = 0; i <= c.head_num_layers; ++i) {
      const Index in = i == 0 ? H : c.head_hidden_size;
      const Index out = i == c.head_num_layers ? c.chunk_size * c.action_dim : c.head_hidden_size;
      ADAPT3R_TRY(auto l, model::load_linear<Scalar>(
                              ws, "_action_head.net." + std::to_string(2 * i) + ".", in, out));
      b.net_.push_back(std::move(l));
    }
    return b;
  }

  [[nodiscard]] const BakuConfig& config() const noexcept { return cfg_; }
  [[nodiscard]] Index chunk_size() const noexcept { return cfg_.chunk_size; }
  [[nodiscard]] Index action_dim() const noexcept { return cfg_.action_dim; }
  /// Width of each of the three input tokens (perception, lowdim, task): embed_dim.
  [[nodiscard]] Index token_dim() const noexcept { return cfg_.embed_dim; }
  [[nodiscard]] Index perception_dim() const noexcept { return cfg_.embed_dim; }
  [[nodiscard]] Index lowdim_dim() const noexcept { return cfg_.embed_dim; }
  [[nodiscard]] Index task_dim() const noexcept { return cfg_.embed_dim; }

  /// Returns the workspace forward() needs on a pool of `threads` participants (1 = no pool).
  [[nodiscard]] WorkspaceSize workspace_size(int threads = 1) const noexcept {
    const Index T = kTokens, w = std::max(cfg_.hidden_dim, cfg_.head_hidden_size);
    WorkspaceSize s;
    s.add<Scalar>(to_size(T * cfg_.embed_dim));
    s.add<Scalar>(to_size(T * cfg_.hidden_dim));
    s.add<Scalar>(to_size(w));
    s.add<Scalar>(to_size(w));
    WorkspaceSize inner;
    for (const auto& blk : blocks_) inner.max(blk.workspace_size(T, threads));
    std::size_t g = wte_.scratch_count(T, threads);
    g = std::max(g, lm_head_.scratch_count(1, threads));
    for (const auto& l : net_) g = std::max(g, l.scratch_count(1, threads));
    WorkspaceSize lin;
    lin.add<Scalar>(g);
    inner.max(lin);
    return s.add(inner);
  }

  /// actions [C·A] row-major (actions[t·A + d]) for `in` (perception, lowdim and task tokens of
  /// embed_dim values each).
  /// @return ok; non_finite_input if an input holds NaN/inf, non_finite_output if finite inputs
  ///         overflowed; in both cases `actions` is all zeros.
  ///         invalid_argument (zeros too) if an input pointer is null or the workspace is smaller
  ///         than workspace_size(pool threads). @pre `actions` is non-null. No allocation, no throw.
  [[nodiscard]] Status forward(const HeadInputs<Scalar>& in, Scalar* actions,
                               Span<std::byte> workspace,
                               ThreadPool* pool = nullptr) const noexcept {
    const Index T = kTokens, E = cfg_.embed_dim, H = cfg_.hidden_dim;
    const Index w = std::max(H, cfg_.head_hidden_size);
    const int threads = pool ? pool->threads() : 1;
    const std::size_t n_out = to_size(cfg_.chunk_size * cfg_.action_dim);
    ADAPT3R_ASSERT(actions, "BakuHead::forward: null output");
    if (!in.perception || !in.lowdim || !in.task ||
        workspace.size() < workspace_size(threads).bytes()) {
      std::memset(actions, 0, n_out * sizeof(Scalar));
      return Status::invalid_argument;
    }
    if (!all_finite(in.perception, E) || !all_finite(in.lowdim, E) || !all_finite(in.task, E)) {
      std::memset(actions, 0, n_out * sizeof(Scalar));
      return Status::non_finite_input;
    }
    Arena arena(workspace);
    Scalar* u = arena.allocate<Scalar>(to_size(T * E)).data();
    Scalar* x = arena.allocate<Scalar>(to_size(T * H)).data();
    Scalar* f[2] = {arena.allocate<Scalar>(to_size(w)).data(),
                    arena.allocate<Scalar>(to_size(w)).data()};
    const std::size_t used = align_workspace(arena.mark());
    const Span<std::byte> rest = workspace.subspan(used, workspace.size() - used);
    // Token order: the prompt (task), perception, lowdim, then the action token (heads.md §3.2).
    const Scalar* tokens[T] = {in.task, in.perception, in.lowdim, action_token_.data()};
    for (Index t = 0; t < T; ++t) std::memcpy(u + t * E, tokens[t], to_size(E) * sizeof(Scalar));

    {
      Arena a(rest);
      const Span<Scalar> s = a.allocate<Scalar>(wte_.scratch_count(T, threads));
      wte_.forward(u, T, x, s, pool);
    }
    detail::sum_into(x, wpe_.data(), x, to_size(T * H));
    const auto L = blocks_.size();
    // Every query keeps at least its own key under the causal mask: the status is always ok.
    for (std::size_t l = 0; l < L; ++l) (void)blocks_[l].forward(x, T, l + 1 == L, rest, pool);

    Arena a(rest);
    std::size_t g = lm_head_.scratch_count(1, threads);
    for (const auto& lin : net_) g = std::max(g, lin.scratch_count(1, threads));
    const Span<Scalar> s = a.allocate<Scalar>(g);
    ln_f_.forward(x + (T - 1) * H, 1, f[0]);
    lm_head_.forward(f[0], 1, f[1], s, pool);
    // Checked here, before the head's ReLUs: the GEMM's fused ReLU maps NaN to 0, which would hide it.
    if (!all_finite(f[1], H)) {
      std::memset(actions, 0, n_out * sizeof(Scalar));
      return Status::non_finite_output;
    }
    const Scalar* cur = f[1];
    for (std::size_t i = 0; i + 1 < net_.size(); ++i) {
      Scalar* dst = f[i % 2];
      net_[i].forward(cur, 1, dst, s, pool, nn::Activation::relu);
      cur = dst;
    }
    net_.back().forward(cur, 1, actions, s, pool);
    if (!all_finite(actions, n_out)) {
      std::memset(actions, 0, n_out * sizeof(Scalar));
      return Status::non_finite_output;
    }
    // tanh, then the reference's clamp to [-1, 1] (a no-op after tanh, kept for NaN-free bounds).
    nn::tanh_in_place(actions, n_out);
    for (std::size_t i = 0; i < n_out; ++i)
      actions[i] = std::clamp(actions[i], Scalar(-1), Scalar(1));
    return Status::ok;
  }

  /// Floating-point operations of one forward (2 per multiply-add of the GEMMs and attention products).
  [[nodiscard]] double flops() const noexcept {
    const double T = kTokens, E = static_cast<double>(cfg_.embed_dim),
                 H = static_cast<double>(cfg_.hidden_dim);
    double macs = T * E * H + H * H;
    for (std::size_t l = 0; l < blocks_.size(); ++l)
      macs += blocks_[l].macs(kTokens, l + 1 == blocks_.size());
    for (const auto& lin : net_)
      macs += static_cast<double>(lin.in_features() * lin.out_features());
    return 2 * macs;
  }

 private:
  BakuConfig cfg_;
  std::vector<Scalar> action_token_;  // trunk._action_token [embed_dim]
  nn::Linear<Scalar> wte_;
  std::vector<Scalar> wpe_;  // wpe.weight rows 0..3 [4, hidden]
  std::vector<detail::GptBlock<Scalar>> blocks_;
  nn::LayerNorm<Scalar> ln_f_;
  nn::Linear<Scalar> lm_head_;
  std::vector<nn::Linear<Scalar>> net_;  // _action_head.net.{0, 2, …, 2·head_num_layers}
};

}  // namespace adapt3r::heads
