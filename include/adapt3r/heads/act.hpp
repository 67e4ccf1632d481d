// SPDX-License-Identifier: MIT
// ActHead: the ACT decoder (DETRVAE at inference: DETR post-norm transformer, zero latent) of heads.md §2.
#pragma once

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
#include "adapt3r/nn/linear.hpp"
#include "adapt3r/nn/norms.hpp"

namespace adapt3r::heads {

/// The `head` object of adapt3r.config for type "act" (docs/model_format.md §3.3).
struct ActConfig {
  std::ptrdiff_t chunk_size = 16;  ///< C, queries = actions per prediction
  std::ptrdiff_t action_dim = 7;   ///< A
  std::ptrdiff_t embed_dim = 256;  ///< D, transformer width = width of every input token
  std::ptrdiff_t n_heads = 8;
  std::ptrdiff_t enc_layers = 4;
  std::ptrdiff_t dec_layers = 7;  ///< only layer 0 reaches the output (heads.md §2.3)
  std::ptrdiff_t dim_feedforward = 1024;
  std::ptrdiff_t latent_dim = 32;

  /// Reads and checks the fields; pre_norm must be false (the only variant the authors ship).
  [[nodiscard]] static Result<ActConfig> read(const model::ConfigReader& head) {
    ActConfig c;
    ADAPT3R_RETURN_IF_ERROR(head.choice("type", {"act"}));
    ADAPT3R_RETURN_IF_ERROR(model::read_sizes(head, {{"chunk_size", &c.chunk_size},
                                                     {"action_dim", &c.action_dim},
                                                     {"embed_dim", &c.embed_dim},
                                                     {"n_heads", &c.n_heads},
                                                     {"enc_layers", &c.enc_layers},
                                                     {"dec_layers", &c.dec_layers},
                                                     {"dim_feedforward", &c.dim_feedforward},
                                                     {"latent_dim", &c.latent_dim}}));
    ADAPT3R_TRY(auto pre, head.boolean_or("pre_norm", false));
    if (pre)
      return head.invalid("pre_norm", "is true: only the post-norm DETR layers are implemented");
    ADAPT3R_RETURN_IF_ERROR(
        model::check_divides(head, "n_heads", c.n_heads, "embed_dim", c.embed_dim));
    return c;
  }
};

/// ACT's action decoder at inference (heads.md §2.2-2.3), batch 1, frame_stack 1:
///
///     memory tokens  X = [task, latent_out_proj(0) = its bias, lowdim, perception]   [4, D]
///     positions      P = additional_pos_embed                                        [4, D]
///     X = EncoderLayer_l(X, P) for l = 0..enc_layers-1      (post-norm, ReLU FFN, no final norm)
///     T = DecoderLayer_0(0, memory X, pos P, query_pos = query_embed)                [C, D]
///     actions = action_head(decoder.norm(T))                                         [C, A]
///
/// Decoder layers 1..dec_layers-1 are not run: the reference computes and discards them (it keeps
/// the first entry of the intermediate stack), so skipping them leaves the result identical. The
/// output is in the normalised action space, not clamped; the Policy un-normalises.
///
/// Thread-safety: immutable after load(); forward() is const, one workspace per concurrent call.
template <class Scalar>
class ActHead {
 public:
  using Index = std::ptrdiff_t;
  static constexpr Index kMemoryTokens = 4;  ///< 2 + 2·frame_stack

  ActHead() = default;

  /// Loads `act_model.*` (policy-level names, heads.md §2.4) for the "head" object `head`. The
  /// training-only tensors (CVAE encoder, cls_embed, encoder_action_proj, latent_proj, is_pad_head,
  /// pos_table) and decoder layers 1.. are marked used without being read.
  static constexpr const char* kType = "act";

  [[nodiscard]] static Result<ActHead> load(model::WeightStore& ws, const model::ConfigReader& head,
                                            const HeadLoadOptions& = {}) {
    ADAPT3R_TRY(auto cfg, ActConfig::read(head));
    const ActConfig& c = cfg;
    const Index D = c.embed_dim;
    const std::string p = "act_model.";
    ActHead h;
    h.cfg_ = c;
    for (Index l = 0; l < c.enc_layers; ++l) {
      ADAPT3R_TRY(auto e, detail::PostNormEncoderLayer<Scalar>::load(
                              ws, p + "transformer.encoder.layers." + std::to_string(l) + ".", D,
                              c.n_heads, c.dim_feedforward));
      h.encoder_.push_back(std::move(e));
    }
    ADAPT3R_TRY(h.decoder0_,
                detail::PostNormDecoderLayer<Scalar>::load(ws, p + "transformer.decoder.layers.0.",
                                                           D, c.n_heads, c.dim_feedforward));
    ADAPT3R_TRY(h.decoder_norm_,
                model::load_layer_norm<Scalar>(ws, p + "transformer.decoder.norm.", D));
    ADAPT3R_TRY(h.action_head_,
                model::load_linear<Scalar>(ws, p + "action_head.", D, c.action_dim));
    ADAPT3R_TRY(h.query_pos_, ws.load_vector<Scalar>(p + "query_embed.weight",
                                                     model::tensor_shape(c.chunk_size, D)));
    ADAPT3R_TRY(h.memory_pos_, ws.load_vector<Scalar>(p + "additional_pos_embed.weight",
                                                      model::tensor_shape(kMemoryTokens, D)));
    // The latent is zero at inference, so latent_out_proj(0) is exactly its bias; the weight is
    // only shape-checked.
    ADAPT3R_RETURN_IF_ERROR(
        ws.tensor(p + "latent_out_proj.weight", model::tensor_shape(D, c.latent_dim)));
    ADAPT3R_TRY(h.latent_token_,
                ws.load_vector<Scalar>(p + "latent_out_proj.bias", model::tensor_shape(D)));

    ws.ignore_indexed(p + "transformer.decoder.layers.", 1, c.dec_layers);
    for (const char* unused : {"encoder.", "cls_embed.", "encoder_action_proj.", "latent_proj.",
                               "is_pad_head.", "pos_table"})
      ws.ignore_prefix(p + unused);
    return h;
  }

  [[nodiscard]] const ActConfig& config() const noexcept { return cfg_; }
  [[nodiscard]] Index chunk_size() const noexcept { return cfg_.chunk_size; }
  [[nodiscard]] Index action_dim() const noexcept { return cfg_.action_dim; }
  /// Width of each of the three input tokens (perception, lowdim, task): embed_dim.
  [[nodiscard]] Index token_dim() const noexcept { return cfg_.embed_dim; }
  [[nodiscard]] Index perception_dim() const noexcept { return cfg_.embed_dim; }
  [[nodiscard]] Index lowdim_dim() const noexcept { return cfg_.embed_dim; }
  [[nodiscard]] Index task_dim() const noexcept { return cfg_.embed_dim; }

  /// Returns the workspace forward() needs on a pool of `threads` participants (1 = no pool).
  [[nodiscard]] WorkspaceSize workspace_size(int threads = 1) const noexcept {
    const Index D = cfg_.embed_dim, C = cfg_.chunk_size, S = kMemoryTokens;
    WorkspaceSize s;
    s.add<Scalar>(to_size(S * D));
    s.add<Scalar>(to_size(C * D));
    WorkspaceSize inner;
    for (const auto& e : encoder_) inner.max(e.workspace_size(S, threads));
    inner.max(decoder0_.workspace_size(C, S, threads));
    WorkspaceSize head;
    head.add<Scalar>(action_head_.scratch_count(C, threads));
    inner.max(head);
    return s.add(inner);
  }

  /// actions [C·A] row-major (actions[t·A + d]) = the decoder's prediction for `in`
  /// (perception, lowdim and task tokens of embed_dim values each), normalised action space.
  /// @return ok; invalid_argument if an input pointer is null or the workspace is smaller than
  ///         workspace_size(pool threads); non_finite_input if an input holds NaN/inf,
  ///         non_finite_output if finite inputs overflowed; on any non-ok status `actions` is
  ///         all zeros. @pre `actions` is non-null. No allocation, no throw.
  [[nodiscard]] Status forward(const HeadInputs<Scalar>& in, Scalar* actions,
                               Span<std::byte> workspace,
                               ThreadPool* pool = nullptr) const noexcept {
    const Index D = cfg_.embed_dim, C = cfg_.chunk_size, S = kMemoryTokens;
    const std::size_t n_out = to_size(C * cfg_.action_dim);
    ADAPT3R_ASSERT(actions, "ActHead::forward: null output");
    if (!in.perception || !in.lowdim || !in.task ||
        workspace.size() < workspace_size(pool ? pool->threads() : 1).bytes()) {
      std::memset(actions, 0, n_out * sizeof(Scalar));
      return Status::invalid_argument;
    }
    if (!all_finite(in.perception, D) || !all_finite(in.lowdim, D) || !all_finite(in.task, D)) {
      std::memset(actions, 0, n_out * sizeof(Scalar));
      return Status::non_finite_input;
    }
    Arena arena(workspace);
    Scalar* x = arena.allocate<Scalar>(to_size(S * D)).data();
    Scalar* t = arena.allocate<Scalar>(to_size(C * D)).data();
    const std::size_t used = align_workspace(arena.mark());
    const Span<std::byte> rest = workspace.subspan(used, workspace.size() - used);
    // Memory order: language, latent, proprioception, perception (heads.md §2.2).
    const Scalar* tokens[S] = {in.task, latent_token_.data(), in.lowdim, in.perception};
    for (Index s = 0; s < S; ++s) std::memcpy(x + s * D, tokens[s], to_size(D) * sizeof(Scalar));

    // No masks anywhere in ACT inference, so the layers' attention status is always ok.
    for (const auto& layer : encoder_) (void)layer.forward(x, memory_pos_.data(), S, rest, pool);
    std::memset(t, 0, to_size(C * D) * sizeof(Scalar));
    (void)decoder0_.forward(t, query_pos_.data(), C, x, memory_pos_.data(), S, rest, pool);
    decoder_norm_.forward(t, C, t);
    Arena head_arena(rest);
    const Span<Scalar> scratch =
        head_arena.allocate<Scalar>(action_head_.scratch_count(C, pool ? pool->threads() : 1));
    action_head_.forward(t, C, actions, scratch, pool);
    if (!finite_or_zero(actions, n_out)) return Status::non_finite_output;
    return Status::ok;
  }

  /// Floating-point operations of one forward (2 per multiply-add of the GEMMs and attention
  /// products; the normalisations and softmaxes are not counted).
  [[nodiscard]] double flops() const noexcept {
    const Index S = kMemoryTokens, C = cfg_.chunk_size;
    double macs = 0;
    for (const auto& e : encoder_) macs += e.macs(S);
    macs += decoder0_.macs(C, S);
    macs += static_cast<double>(C * cfg_.embed_dim * cfg_.action_dim);
    return 2 * macs;
  }

 private:
  ActConfig cfg_;
  std::vector<detail::PostNormEncoderLayer<Scalar>> encoder_;
  detail::PostNormDecoderLayer<Scalar> decoder0_;
  nn::LayerNorm<Scalar> decoder_norm_;
  nn::Linear<Scalar> action_head_;
  std::vector<Scalar> query_pos_;     // query_embed.weight [C, D]
  std::vector<Scalar> memory_pos_;    // additional_pos_embed.weight [4, D]
  std::vector<Scalar> latent_token_;  // latent_out_proj.bias [D]
};

}  // namespace adapt3r::heads
