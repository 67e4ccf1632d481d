// SPDX-License-Identifier: MIT
// Transformer layers of the heads: DETR post-norm encoder/decoder layers (ACT) and the GPT block (BAKU).
#pragma once

#include <cmath>
#include <cstddef>
#include <string>
#include <utility>
#include <vector>

#include "adapt3r/compute/gemm.hpp"
#include "adapt3r/compute/thread_pool.hpp"
#include "adapt3r/compute/workspace.hpp"
#include "adapt3r/config.hpp"
#include "adapt3r/core/index.hpp"
#include "adapt3r/core/result.hpp"
#include "adapt3r/core/span.hpp"
#include "adapt3r/core/status.hpp"
#include "adapt3r/model/config_reader.hpp"
#include "adapt3r/model/torch_modules.hpp"
#include "adapt3r/model/weight_store.hpp"
#include "adapt3r/nn/activations.hpp"
#include "adapt3r/nn/attention.hpp"
#include "adapt3r/nn/linear.hpp"
#include "adapt3r/nn/norms.hpp"

namespace adapt3r::heads::detail {

using Index = std::ptrdiff_t;
using model::load_layer_norm;
using model::load_linear;
using model::tensor_shape;

/// out[i] = a[i] + b[i] (a residual sum in PyTorch's operand order; out may alias a or b).
template <class Scalar>
inline void sum_into(const Scalar* a, const Scalar* b, Scalar* out, std::size_t n) noexcept {
  for (std::size_t i = 0; i < n; ++i) out[i] = a[i] + b[i];
}

/// DETR's post-norm TransformerEncoderLayer (heads.md §2.3), eval mode, no masks:
///   x = norm1(x + MHA(q = k = x + pos, v = x));  x = norm2(x + linear2(relu(linear1(x)))).
template <class Scalar>
class PostNormEncoderLayer {
 public:
  [[nodiscard]] static Result<PostNormEncoderLayer> load(model::WeightStore& ws,
                                                         const std::string& prefix, Index D,
                                                         Index heads, Index ffn) {
    PostNormEncoderLayer l;
    ADAPT3R_TRY(l.attn_,
                model::load_multihead_attention<Scalar>(ws, prefix + "self_attn.", D, heads));
    ADAPT3R_TRY(l.linear1_, load_linear<Scalar>(ws, prefix + "linear1.", D, ffn));
    ADAPT3R_TRY(l.linear2_, load_linear<Scalar>(ws, prefix + "linear2.", ffn, D));
    ADAPT3R_TRY(l.norm1_, load_layer_norm<Scalar>(ws, prefix + "norm1.", D));
    ADAPT3R_TRY(l.norm2_, load_layer_norm<Scalar>(ws, prefix + "norm2.", D));
    l.D_ = D;
    l.F_ = ffn;
    return l;
  }

  [[nodiscard]] WorkspaceSize workspace_size(Index S, int threads) const noexcept {
    WorkspaceSize s;
    s.add<Scalar>(to_size(S * D_));
    s.add<Scalar>(to_size(S * D_));
    s.add<Scalar>(to_size(S * F_));
    return s.add<Scalar>(scratch(S, threads));
  }

  /// Updates x [S, D] in place; pos [S, D]. @return the attention's status (ok without masks).
  [[nodiscard]] Status forward(Scalar* x, const Scalar* pos, Index S, Span<std::byte> workspace,
                               ThreadPool* pool) const noexcept {
    const int threads = pool ? pool->threads() : 1;
    Arena arena(workspace);
    Scalar* xp = arena.allocate<Scalar>(to_size(S * D_)).data();
    Scalar* a = arena.allocate<Scalar>(to_size(S * D_)).data();
    Scalar* h = arena.allocate<Scalar>(to_size(S * F_)).data();
    const Span<Scalar> s = arena.allocate<Scalar>(scratch(S, threads));
    const std::size_t n = to_size(S * D_);
    sum_into(x, pos, xp, n);
    const Status st = attn_.forward(xp, S, xp, x, S, a, nn::AttentionMasks{}, s, pool);
    sum_into(x, a, a, n);
    norm1_.forward(a, S, x);
    linear1_.forward(x, S, h, s, pool, nn::Activation::relu);
    linear2_.forward(h, S, a, s, pool);
    sum_into(x, a, a, n);
    norm2_.forward(a, S, x);
    return st;
  }

  /// Multiply-adds of one forward over S tokens.
  [[nodiscard]] double macs(Index S) const noexcept {
    const double d = static_cast<double>(D_), s = static_cast<double>(S),
                 f = static_cast<double>(F_);
    return 4 * s * d * d + 2 * s * s * d + 2 * s * d * f;
  }

 private:
  [[nodiscard]] std::size_t scratch(Index S, int threads) const noexcept {
    std::size_t g = attn_.scratch_count(S, S, threads);
    g = std::max(g, linear1_.scratch_count(S, threads));
    return std::max(g, linear2_.scratch_count(S, threads));
  }

  nn::MultiheadAttention<Scalar> attn_;
  nn::Linear<Scalar> linear1_, linear2_;
  nn::LayerNorm<Scalar> norm1_, norm2_;
  Index D_ = 0, F_ = 0;
};

/// DETR's post-norm TransformerDecoderLayer (heads.md §2.3), eval mode, no masks:
///   t = norm1(t + MHA(q = k = t + qpos, v = t))
///   t = norm2(t + MHA(q = t + qpos, k = memory + pos, v = memory))
///   t = norm3(t + linear2(relu(linear1(t))))
template <class Scalar>
class PostNormDecoderLayer {
 public:
  [[nodiscard]] static Result<PostNormDecoderLayer> load(model::WeightStore& ws,
                                                         const std::string& prefix, Index D,
                                                         Index heads, Index ffn) {
    PostNormDecoderLayer l;
    ADAPT3R_TRY(l.self_attn_,
                model::load_multihead_attention<Scalar>(ws, prefix + "self_attn.", D, heads));
    ADAPT3R_TRY(l.cross_attn_,
                model::load_multihead_attention<Scalar>(ws, prefix + "multihead_attn.", D, heads));
    ADAPT3R_TRY(l.linear1_, load_linear<Scalar>(ws, prefix + "linear1.", D, ffn));
    ADAPT3R_TRY(l.linear2_, load_linear<Scalar>(ws, prefix + "linear2.", ffn, D));
    for (int i = 0; i < 3; ++i) {
      const std::string name = prefix + "norm" + std::to_string(i + 1) + ".";
      ADAPT3R_TRY(l.norm_[i], load_layer_norm<Scalar>(ws, name, D));
    }
    l.D_ = D;
    l.F_ = ffn;
    return l;
  }

  [[nodiscard]] WorkspaceSize workspace_size(Index L, Index S, int threads) const noexcept {
    WorkspaceSize s;
    s.add<Scalar>(to_size(L * D_));
    s.add<Scalar>(to_size(L * D_));
    s.add<Scalar>(to_size(S * D_));
    s.add<Scalar>(to_size(L * F_));
    return s.add<Scalar>(scratch(L, S, threads));
  }

  /// Updates t [L, D] in place; qpos [L, D], memory and pos [S, D].
  /// @return the attentions' status (ok without masks).
  [[nodiscard]] Status forward(Scalar* t, const Scalar* qpos, Index L, const Scalar* memory,
                               const Scalar* pos, Index S, Span<std::byte> workspace,
                               ThreadPool* pool) const noexcept {
    const int threads = pool ? pool->threads() : 1;
    Arena arena(workspace);
    Scalar* tq = arena.allocate<Scalar>(to_size(L * D_)).data();
    Scalar* a = arena.allocate<Scalar>(to_size(L * D_)).data();
    Scalar* mk = arena.allocate<Scalar>(to_size(S * D_)).data();
    Scalar* h = arena.allocate<Scalar>(to_size(L * F_)).data();
    const Span<Scalar> s = arena.allocate<Scalar>(scratch(L, S, threads));
    const std::size_t n = to_size(L * D_);
    sum_into(t, qpos, tq, n);
    Status st = self_attn_.forward(tq, L, tq, t, L, a, nn::AttentionMasks{}, s, pool);
    sum_into(t, a, a, n);
    norm_[0].forward(a, L, t);
    sum_into(t, qpos, tq, n);
    sum_into(memory, pos, mk, to_size(S * D_));
    const Status st2 = cross_attn_.forward(tq, L, mk, memory, S, a, nn::AttentionMasks{}, s, pool);
    if (st == Status::ok) st = st2;
    sum_into(t, a, a, n);
    norm_[1].forward(a, L, t);
    linear1_.forward(t, L, h, s, pool, nn::Activation::relu);
    linear2_.forward(h, L, a, s, pool);
    sum_into(t, a, a, n);
    norm_[2].forward(a, L, t);
    return st;
  }

  [[nodiscard]] double macs(Index L, Index S) const noexcept {
    const double d = static_cast<double>(D_), l = static_cast<double>(L),
                 s = static_cast<double>(S), f = static_cast<double>(F_);
    return (4 * l * d * d + 2 * l * l * d) + (2 * l * d * d + 2 * s * d * d + 2 * l * s * d) +
           2 * l * d * f;
  }

 private:
  [[nodiscard]] std::size_t scratch(Index L, Index S, int threads) const noexcept {
    std::size_t g = self_attn_.scratch_count(L, L, threads);
    g = std::max(g, cross_attn_.scratch_count(L, S, threads));
    g = std::max(g, linear1_.scratch_count(L, threads));
    return std::max(g, linear2_.scratch_count(L, threads));
  }

  nn::MultiheadAttention<Scalar> self_attn_, cross_attn_;
  nn::Linear<Scalar> linear1_, linear2_;
  nn::LayerNorm<Scalar> norm_[3];
  Index D_ = 0, F_ = 0;
};

/// nanoGPT's pre-norm Block as BAKU's GPT uses it (heads.md §3.1), eval mode:
///   x = x + c_proj(causal_attention(c_attn(ln_1(x))));  x = x + mlp.c_proj(gelu_tanh(mlp.c_fc(ln_2(x)))).
/// c_attn's output columns are [q | k | v]; head h uses columns [h·hd, (h+1)·hd) of each; the scores
/// are (q·kᵀ)·(1/√hd), key j > query i masked. The `attn.bias` buffer (the causal mask) is not read:
/// the mask is the lower triangle by construction.
template <class Scalar>
class GptBlock {
 public:
  [[nodiscard]] static Result<GptBlock> load(model::WeightStore& ws, const std::string& prefix,
                                             Index E, Index heads) {
    if (E <= 0 || heads <= 0 || E % heads != 0)
      return make_error(ErrorCode::invalid_config, "GptBlock: n_head " + std::to_string(heads) +
                                                       " does not divide the width " +
                                                       std::to_string(E));
    GptBlock b;
    ADAPT3R_TRY(b.ln1_, load_layer_norm<Scalar>(ws, prefix + "ln_1.", E));
    ADAPT3R_TRY(b.c_attn_, load_linear<Scalar>(ws, prefix + "attn.c_attn.", E, 3 * E));
    ADAPT3R_TRY(b.attn_proj_, load_linear<Scalar>(ws, prefix + "attn.c_proj.", E, E));
    ADAPT3R_TRY(b.ln2_, load_layer_norm<Scalar>(ws, prefix + "ln_2.", E));
    ADAPT3R_TRY(b.fc_, load_linear<Scalar>(ws, prefix + "mlp.c_fc.", E, 4 * E));
    ADAPT3R_TRY(b.mlp_proj_, load_linear<Scalar>(ws, prefix + "mlp.c_proj.", 4 * E, E));
    b.E_ = E;
    b.H_ = heads;
    return b;
  }

  [[nodiscard]] WorkspaceSize workspace_size(Index T, int threads) const noexcept {
    WorkspaceSize s;
    s.add<Scalar>(to_size(T * E_));
    s.add<Scalar>(to_size(T * 3 * E_));
    s.add<Scalar>(to_size(T * E_));
    s.add<Scalar>(to_size(T * 4 * E_));
    s.add<bool>(to_size(T * T));
    return s.add<Scalar>(scratch(T, threads));
  }

  /// Updates x [T, E] in place. With `last_only`, only row T-1 is updated (the others are still
  /// read as keys and values): what the block after the last one needs for one readout token.
  [[nodiscard]] Status forward(Scalar* x, Index T, bool last_only, Span<std::byte> workspace,
                               ThreadPool* pool) const noexcept {
    const int threads = pool ? pool->threads() : 1;
    const Index E = E_, hd = E_ / H_;
    Arena arena(workspace);
    Scalar* h = arena.allocate<Scalar>(to_size(T * E)).data();
    Scalar* qkv = arena.allocate<Scalar>(to_size(T * 3 * E)).data();
    Scalar* y = arena.allocate<Scalar>(to_size(T * E)).data();
    Scalar* m = arena.allocate<Scalar>(to_size(T * 4 * E)).data();
    bool* blocked = arena.allocate<bool>(to_size(T * T)).data();
    const Span<Scalar> s = arena.allocate<Scalar>(scratch(T, threads));
    for (Index i = 0; i < T; ++i)
      for (Index j = 0; j < T; ++j) blocked[i * T + j] = j > i;

    ln1_.forward(x, T, h);
    c_attn_.forward(h, T, qkv, s, pool);
    // PyTorch multiplies the product by 1/√hd (exact for the power-of-four head widths in use).
    const Scalar scale = static_cast<Scalar>(1.0 / std::sqrt(static_cast<double>(hd)));
    const Index r0 = last_only ? T - 1 : 0;  // first query row computed
    const Index L = T - r0;
    nn::AttentionMasks masks;
    masks.attn = last_only ? nullptr : blocked;  // the last row attends every key
    Status st = Status::ok;
    // The per-head products are T×T×hd (a few thousand multiply-adds): no pool, a dispatch costs more.
    for (Index hh = 0; hh < H_; ++hh) {
      const Status sh = nn::attention<Scalar>(L, T, hd, hd, qkv + r0 * 3 * E + hh * hd, 3 * E,
                                              qkv + E + hh * hd, 3 * E, qkv + 2 * E + hh * hd,
                                              3 * E, y + hh * hd, E, scale, masks, s, nullptr);
      if (sh != Status::ok) st = sh;
    }
    Scalar* xr = x + r0 * E;
    const std::size_t n = to_size(L * E);
    attn_proj_.forward(y, L, h, s, pool);
    sum_into(xr, h, xr, n);
    ln2_.forward(xr, L, h);
    fc_.forward(h, L, m, s, pool, nn::Activation::gelu_tanh);
    mlp_proj_.forward(m, L, y, s, pool);
    sum_into(xr, y, xr, n);
    return st;
  }

  [[nodiscard]] double macs(Index T, bool last_only) const noexcept {
    const double e = static_cast<double>(E_), t = static_cast<double>(T), l = last_only ? 1.0 : t;
    return 3 * t * e * e + 2 * l * t * e + l * e * e + 8 * l * e * e;
  }

 private:
  [[nodiscard]] std::size_t scratch(Index T, int threads) const noexcept {
    const Index hd = E_ / H_;
    std::size_t g = nn::attention_scratch_count<Scalar>(T, T, hd, hd, threads);
    g = std::max(g, c_attn_.scratch_count(T, threads));
    g = std::max(g, attn_proj_.scratch_count(T, threads));
    g = std::max(g, fc_.scratch_count(T, threads));
    return std::max(g, mlp_proj_.scratch_count(T, threads));
  }

  nn::LayerNorm<Scalar> ln1_, ln2_;
  nn::Linear<Scalar> c_attn_, attn_proj_, fc_, mlp_proj_;
  Index E_ = 0, H_ = 1;
};

}  // namespace adapt3r::heads::detail
