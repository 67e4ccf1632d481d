// SPDX-License-Identifier: MIT
// Scaled dot-product attention and torch.nn.MultiheadAttention (packed in_proj, masks), forward.
#pragma once

#include <cmath>
#include <cstddef>
#include <string>
#include <vector>

#include "adapt3r/compute/gemm.hpp"
#include "adapt3r/config.hpp"
#include "adapt3r/core/index.hpp"
#include "adapt3r/core/result.hpp"
#include "adapt3r/core/span.hpp"
#include "adapt3r/core/status.hpp"
#include "adapt3r/nn/softmax.hpp"

namespace adapt3r::nn {

/// Masks in PyTorch nn.MultiheadAttention's convention: **true = not allowed to attend**.
/// Either may be null.
struct AttentionMasks {
  const bool* key_padding = nullptr;  ///< [S]: true = key s is padding, ignored by every query
  const bool* attn = nullptr;         ///< [L, S] row-major: true = query l may not attend key s
};

/// Returns the scratch elements attention() needs (scores [L, S] and the two GEMMs' buffers).
template <class Scalar>
[[nodiscard]] std::size_t attention_scratch_count(std::ptrdiff_t L, std::ptrdiff_t S,
                                                  std::ptrdiff_t d, std::ptrdiff_t dv,
                                                  int threads) noexcept {
  const std::size_t scores = align_workspace(to_size(L * S) * sizeof(Scalar)) / sizeof(Scalar);
  const std::size_t keep = align_workspace(to_size(L * S)) / sizeof(Scalar) + 1;
  const std::size_t g1 = gemm_scratch_count<Scalar>(L, S, d, threads);
  const std::size_t g2 = gemm_scratch_count<Scalar>(L, dv, S, threads);
  return scores + keep + (g1 > g2 ? g1 : g2);
}

/// One head: O[L, dv] = softmax(scale·Q·Kᵀ, masked) · V, with Q [L, d], K [S, d], V [S, dv]
/// row-major with leading dimensions (so heads can be column slices of wider matrices).
/// Scaling is applied to Q's product by multiplying the scores (scale = 1 when Q is already
/// scaled, as MultiheadAttention does).
/// @return Status::fully_masked if some query could attend no key: its output row is zeros
///         (PyTorch 1.13/2.4 give NaN there, PyTorch ≥ 2.5's math path zeros). No allocation.
template <class Scalar>
[[nodiscard]] Status attention(std::ptrdiff_t L, std::ptrdiff_t S, std::ptrdiff_t d,
                               std::ptrdiff_t dv, const Scalar* Q, std::ptrdiff_t ldq,
                               const Scalar* K, std::ptrdiff_t ldk, const Scalar* V,
                               std::ptrdiff_t ldv, Scalar* O, std::ptrdiff_t ldo, Scalar scale,
                               const AttentionMasks& masks, Span<Scalar> scratch,
                               ThreadPool* pool = nullptr) noexcept {
  const int threads = pool ? pool->threads() : 1;
  ADAPT3R_ASSERT(scratch.size() >= attention_scratch_count<Scalar>(L, S, d, dv, threads),
                 "nn::attention: scratch too small");
  const std::size_t n_scores = to_size(L * S);
  Scalar* scores = scratch.data();
  const std::size_t scores_len = align_workspace(n_scores * sizeof(Scalar)) / sizeof(Scalar);
  bool* keep = reinterpret_cast<bool*>(scores + scores_len);
  const std::size_t keep_len = align_workspace(n_scores) / sizeof(Scalar) + 1;
  const Span<Scalar> gs =
      scratch.subspan(scores_len + keep_len, scratch.size() - scores_len - keep_len);

  const GemmEpilogue<Scalar> plain;
  gemm<Scalar>(L, S, d, Q, ldq, Transpose::no, K, ldk, Transpose::yes, scores, S, plain, gs, pool);
  if (scale != Scalar(1)) {
    for (std::size_t i = 0; i < n_scores; ++i) scores[i] *= scale;
  }
  const bool masked = masks.key_padding || masks.attn;
  if (masked) {
    for (std::ptrdiff_t l = 0; l < L; ++l) {
      for (std::ptrdiff_t s = 0; s < S; ++s) {
        const bool off =
            (masks.key_padding && masks.key_padding[s]) || (masks.attn && masks.attn[l * S + s]);
        keep[l * S + s] = !off;
      }
    }
  }
  const Status st = softmax_rows(scores, L, S, S, masked ? keep : nullptr, S);
  gemm<Scalar>(L, dv, S, scores, S, Transpose::no, V, ldv, Transpose::no, O, ldo, plain, gs, pool);
  return st;
}

/// torch.nn.MultiheadAttention (batch 1, sequences as [tokens, E] rows), forward in eval mode:
/// Q = x_q·W_qᵀ + b_q (likewise K, V, from the packed in_proj [3E, E] = [W_q; W_k; W_v]),
/// each head h uses columns [h·E/H, (h+1)·E/H), Q is divided by √(E/H) before Q·Kᵀ (as PyTorch),
/// softmax over keys, heads concatenated in order, then out_proj.
template <class Scalar>
class MultiheadAttention {
 public:
  MultiheadAttention() = default;

  /// in_proj_weight [3E, E], in_proj_bias [3E] or empty, out_proj_weight [E, E],
  /// out_proj_bias [E] or empty (bias=False).
  [[nodiscard]] static Result<MultiheadAttention> create(Span<const Scalar> in_proj_weight,
                                                         Span<const Scalar> in_proj_bias,
                                                         Span<const Scalar> out_proj_weight,
                                                         Span<const Scalar> out_proj_bias,
                                                         std::ptrdiff_t embed_dim,
                                                         std::ptrdiff_t num_heads) {
    const std::ptrdiff_t E = embed_dim;
    if (E <= 0 || num_heads <= 0 || E % num_heads != 0) {
      return make_error(ErrorCode::invalid_config,
                        "nn::MultiheadAttention: embed_dim " + std::to_string(E) +
                            " is not divisible by num_heads " + std::to_string(num_heads));
    }
    const auto e = to_size(E);
    if (in_proj_weight.size() != 3 * e * e || out_proj_weight.size() != e * e ||
        (!in_proj_bias.empty() && in_proj_bias.size() != 3 * e) ||
        (!out_proj_bias.empty() && out_proj_bias.size() != e)) {
      return make_error(
          ErrorCode::shape_mismatch,
          "nn::MultiheadAttention: expected in_proj [3E, E], out_proj [E, E] with E = " +
              std::to_string(E));
    }
    MultiheadAttention m;
    m.E_ = E;
    m.H_ = num_heads;
    for (std::size_t j = 0; j < 3; ++j) {
      ADAPT3R_TRY(m.w_in_[j], PackedMatrix<Scalar>::pack_b(in_proj_weight.data() + j * e * e, E, E,
                                                           E, Transpose::yes));
    }
    ADAPT3R_TRY(m.w_out_,
                PackedMatrix<Scalar>::pack_b(out_proj_weight.data(), E, E, E, Transpose::yes));
    m.b_in_.assign(3 * e, Scalar(0));
    if (!in_proj_bias.empty()) m.b_in_.assign(in_proj_bias.begin(), in_proj_bias.end());
    m.b_out_.assign(e, Scalar(0));
    if (!out_proj_bias.empty()) m.b_out_.assign(out_proj_bias.begin(), out_proj_bias.end());
    return m;
  }

  [[nodiscard]] std::ptrdiff_t embed_dim() const noexcept { return E_; }
  [[nodiscard]] std::ptrdiff_t num_heads() const noexcept { return H_; }

  /// Returns the scratch elements forward() needs for L queries and S keys.
  [[nodiscard]] std::size_t scratch_count(std::ptrdiff_t L, std::ptrdiff_t S,
                                          int threads) const noexcept {
    const std::ptrdiff_t hd = E_ / H_;
    const std::size_t proj = buf(L) + 2 * buf(S) + buf(L);
    const std::size_t g_in =
        gemm_scratch_count<Scalar>(L > S ? L : S, E_, E_, threads, false, true);
    const std::size_t g_att = attention_scratch_count<Scalar>(L, S, hd, hd, threads);
    return proj + (g_in > g_att ? g_in : g_att);
  }

  /// out[L, E] = MHA(query [L, E], key [S, E], value [S, E]) with the masks (true = blocked).
  /// @return Status::fully_masked if a query could attend no key: its attention output is
  ///         zeros before out_proj (so its out row is out_proj's bias); PyTorch gives NaN.
  /// @pre out does not alias the inputs. No allocation.
  [[nodiscard]] Status forward(const Scalar* query, std::ptrdiff_t L, const Scalar* key,
                               const Scalar* value, std::ptrdiff_t S, Scalar* out,
                               const AttentionMasks& masks, Span<Scalar> scratch,
                               ThreadPool* pool = nullptr) const noexcept {
    const int threads = pool ? pool->threads() : 1;
    ADAPT3R_ASSERT(scratch.size() >= scratch_count(L, S, threads),
                   "nn::MultiheadAttention::forward: scratch too small");
    const std::ptrdiff_t E = E_, hd = E_ / H_;
    Scalar* q = scratch.data();
    Scalar* k = q + buf(L);
    Scalar* v = k + buf(S);
    Scalar* o = v + buf(S);
    const std::size_t used = 2 * buf(L) + 2 * buf(S);
    const Span<Scalar> rest = scratch.subspan(used, scratch.size() - used);

    project(query, L, 0, q, rest, pool);
    project(key, S, 1, k, rest, pool);
    project(value, S, 2, v, rest, pool);
    // PyTorch 1.13 divides q by √head_dim (2.x multiplies by its reciprocal: ≤ 1 ulp apart).
    const Scalar div = static_cast<Scalar>(std::sqrt(static_cast<double>(hd)));
    for (std::ptrdiff_t i = 0; i < L * E; ++i) q[i] = q[i] / div;

    Status status = Status::ok;
    for (std::ptrdiff_t h = 0; h < H_; ++h) {
      const Status s = attention<Scalar>(L, S, hd, hd, q + h * hd, E, k + h * hd, E, v + h * hd, E,
                                         o + h * hd, E, Scalar(1), masks, rest, pool);
      if (s != Status::ok) status = s;
    }
    GemmEpilogue<Scalar> epi;
    epi.col_bias = b_out_.data();
    gemm<Scalar>(L, o, E, Transpose::no, w_out_, out, E, epi, rest, pool);
    return status;
  }

 private:
  [[nodiscard]] std::size_t buf(std::ptrdiff_t rows) const noexcept {
    return align_workspace(to_size(rows * E_) * sizeof(Scalar)) / sizeof(Scalar);
  }
  void project(const Scalar* x, std::ptrdiff_t rows, std::size_t j, Scalar* y, Span<Scalar> s,
               ThreadPool* pool) const noexcept {
    GemmEpilogue<Scalar> epi;
    epi.col_bias = b_in_.data() + j * to_size(E_);
    gemm<Scalar>(rows, x, E_, Transpose::no, w_in_[j], y, E_, epi, s, pool);
  }

  PackedMatrix<Scalar> w_in_[3];
  PackedMatrix<Scalar> w_out_;
  std::vector<Scalar> b_in_, b_out_;
  std::ptrdiff_t E_ = 0, H_ = 1;
};

}  // namespace adapt3r::nn
