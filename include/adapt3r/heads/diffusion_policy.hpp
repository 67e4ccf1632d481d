// SPDX-License-Identifier: MIT
// DiffusionPolicyHead: global conditioning, ConditionalUnet1D and the DDIM loop (heads.md §4).
#pragma once

#include <cmath>
#include <cstddef>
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
#include "adapt3r/heads/ddim.hpp"
#include "adapt3r/heads/detail/diffusion_layers.hpp"
#include "adapt3r/heads/head_inputs.hpp"
#include "adapt3r/heads/unet1d.hpp"
#include "adapt3r/model/config_reader.hpp"
#include "adapt3r/model/torch_modules.hpp"
#include "adapt3r/model/weight_store.hpp"
#include "adapt3r/nn/linear.hpp"

namespace adapt3r::heads {

/// The authors' Diffusion Policy decoder for batch 1, frame_stack 1 (heads.md §4):
///   cond = [obs_proj([z_perc, z_low]), task]                        (§4.2, obs first)
///   x = x_T (the caller's noise); for t in timesteps: x = DDIM(UNet(x, t, cond), t, x)
/// and returns x [C, A] in the normalised action space (always within ±clip_sample_range
/// after the last step when clip_sample is on).
///
/// Weights are read by their policy-level names (`networks.obs_proj.*`,
/// `networks.diffusion_model.net.*`). The 10 timesteps are known up front, so the FiLM rows of
/// all steps are computed by one GEMM per forward (their ≈11 M weights are read once, not ten
/// times); every denoising step then streams the convolution weights once.
///
/// Thread-safety: immutable after load(); forward() is const, one workspace per concurrent call.
template <class Scalar>
class DiffusionPolicyHead {
 public:
  using Index = std::ptrdiff_t;

  static constexpr const char* kType = "diffusion_policy";
  using LoadOptions = HeadLoadOptions;

  DiffusionPolicyHead() = default;

  /// Loads the head from the `head` object of adapt3r.config (docs/model_format.md §3.3).
  /// Rejected with a message naming the field: chunk sizes the UNet cannot run (not a multiple
  /// of 4 with three down_dims), scheduler settings the DDIM does not implement, inconsistent
  /// widths. Missing or misshaped tensors are errors naming tensor, expected and actual shape.
  [[nodiscard]] static Result<DiffusionPolicyHead> load(model::WeightStore& ws,
                                                        const model::ConfigReader& head,
                                                        const LoadOptions& options = {}) {
    ADAPT3R_TRY(auto type, head.string("type"));
    if (type != "diffusion_policy") return head.invalid("type", "must be \"diffusion_policy\"");
    Unet1dConfig u;
    ADAPT3R_TRY(auto chunk, head.integer("chunk_size", 1, 1 << 16));
    ADAPT3R_TRY(auto action, head.integer("action_dim", 1, 1 << 16));
    ADAPT3R_TRY(auto embed, head.integer("embed_dim", 1, 1 << 16));
    ADAPT3R_TRY(auto low, head.integer("lowdim_embed_dim", 1, 1 << 16));
    ADAPT3R_TRY(auto dims, head.integers("down_dims", 1, 1 << 16));
    if (dims.empty()) return head.invalid("down_dims", "must not be empty");
    ADAPT3R_TRY(auto kernel, head.integer_or("kernel_size", 3, 1, 63));
    ADAPT3R_TRY(auto groups, head.integer_or("n_groups", 8, 1, 1 << 16));
    ADAPT3R_TRY(auto dsed, head.integer("diffusion_step_embed_dim", 4, 1 << 16));
    ADAPT3R_TRY(auto gcd, head.integer("global_cond_dim", 2, 1 << 17));
    if (gcd <= embed)
      return head.invalid("global_cond_dim",
                          "must exceed embed_dim (cond = [obs_emb (embed_dim), task token])");
    const Index levels = static_cast<Index>(dims.size());
    if (levels <= 16 && chunk % (Index(1) << (levels - 1)))
      return head.invalid("chunk_size",
                          std::to_string(chunk) + " is not a multiple of " +
                              std::to_string(Index(1) << (levels - 1)) +
                              ": the authors' UNet only runs such chunk sizes (its skip "
                              "connections fail to concatenate otherwise)");
    ADAPT3R_TRY(auto ddim_cfg, DdimConfig::read(head));
    u.input_dim = static_cast<std::ptrdiff_t>(action);
    u.global_cond_dim = static_cast<std::ptrdiff_t>(gcd);
    u.step_embed_dim = static_cast<std::ptrdiff_t>(dsed);
    u.down_dims.assign(dims.begin(), dims.end());
    u.kernel_size = static_cast<std::ptrdiff_t>(kernel);
    u.n_groups = static_cast<std::ptrdiff_t>(groups);
    u.horizon = static_cast<std::ptrdiff_t>(chunk);

    DiffusionPolicyHead h;
    h.embed_ = static_cast<std::ptrdiff_t>(embed);
    h.lowdim_ = static_cast<std::ptrdiff_t>(low);
    h.task_ = static_cast<std::ptrdiff_t>(gcd - embed);
    ADAPT3R_TRY(h.ddim_, DdimScheduler<Scalar>::create(ddim_cfg));
    const Index obs_in = h.embed_ + h.lowdim_;
    ADAPT3R_TRY(h.obs_proj_,
                model::load_linear<Scalar>(ws, "networks.obs_proj.", obs_in, h.embed_));
    ADAPT3R_TRY(h.unet_, ConditionalUnet1D<Scalar>::load(ws, u, options.weights));
    h.precision_ = options.weights;
    return h;
  }

  [[nodiscard]] Index chunk_size() const noexcept { return unet_.config().horizon; }
  [[nodiscard]] Index action_dim() const noexcept { return unet_.config().input_dim; }
  /// Widths of the three inputs: z_perc, z_low, task token.
  [[nodiscard]] Index perception_dim() const noexcept { return embed_; }
  [[nodiscard]] Index lowdim_dim() const noexcept { return lowdim_; }
  [[nodiscard]] Index task_dim() const noexcept { return task_; }
  [[nodiscard]] WeightPrecision weight_precision() const noexcept { return precision_; }
  [[nodiscard]] const DdimScheduler<Scalar>& scheduler() const noexcept { return ddim_; }
  [[nodiscard]] const ConditionalUnet1D<Scalar>& unet() const noexcept { return unet_; }

  /// Workspace of forward() on `threads` participants.
  [[nodiscard]] WorkspaceSize workspace_size(int threads = 1) const noexcept {
    const Index S = ddim_.num_steps(), gd = unet_.global_feature_dim();
    WorkspaceSize s;
    s.add<Scalar>(to_size(embed_ + lowdim_));
    s.add<Scalar>(to_size(unet_.config().global_cond_dim));
    s.add<Scalar>(to_size(S * gd));
    s.add<Scalar>(to_size(unet_.film_size() * S));
    s.add<Scalar>(to_size(chunk_size() * action_dim()));
    WorkspaceSize inner;
    inner.add<Scalar>(obs_proj_.scratch_count(1, threads));
    inner.max(unet_.step_embedding_workspace_size(S, threads))
        .max(unet_.film_workspace_size(S, threads))
        .max(unet_.pass_workspace_size(threads));
    s.add(inner);
    return s;
  }

  /// actions [C·A] (row-major [C, A], normalised space) from the encoder tokens and the initial
  /// sample in.noise [C·A] (x_T, standard normal; see policy::NormalNoise when none is given).
  /// @return ok; invalid_argument if in.noise.size() != C·A, an input pointer is null or the
  ///         workspace is smaller than workspace_size(pool threads); non_finite_input if an
  ///         input is NaN/inf or the result is not finite (actions are zeros on any non-ok status).
  /// @pre actions does not alias the inputs.
  /// Never allocates, never throws.
  [[nodiscard]] Status forward(const HeadInputs<Scalar>& in, Scalar* actions,
                               Span<std::byte> workspace,
                               ThreadPool* pool = nullptr) const noexcept {
    const Index n = chunk_size() * action_dim();
    const Span<const Scalar> noise = in.noise;
    const int threads = pool ? pool->threads() : 1;
    if (noise.size() != to_size(n) || !in.perception || !in.lowdim || !in.task ||
        workspace.size() < workspace_size(threads).bytes()) {
      zero(actions, n);
      return Status::invalid_argument;
    }
    if (!all_finite(in.perception, embed_) || !all_finite(in.lowdim, lowdim_) ||
        !all_finite(in.task, task_) || !all_finite(noise.data(), n)) {
      zero(actions, n);
      return Status::non_finite_input;
    }
    Arena arena(workspace);
    const Index S = ddim_.num_steps(), gd = unet_.global_feature_dim(),
                dsed = unet_.config().step_embed_dim;
    Scalar* obs = arena.allocate<Scalar>(to_size(embed_ + lowdim_)).data();
    Scalar* cond = arena.allocate<Scalar>(to_size(unet_.config().global_cond_dim)).data();
    Scalar* g = arena.allocate<Scalar>(to_size(S * gd)).data();
    Scalar* film_rows = arena.allocate<Scalar>(to_size(S * unet_.film_size())).data();
    Scalar* eps = arena.allocate<Scalar>(to_size(n)).data();
    const std::size_t used = align_workspace(arena.mark());
    const Span<std::byte> rest = workspace.subspan(used, workspace.size() - used);

    for (Index i = 0; i < embed_; ++i) obs[i] = in.perception[i];
    for (Index i = 0; i < lowdim_; ++i) obs[embed_ + i] = in.lowdim[i];
    {
      Arena inner(rest);
      obs_proj_.forward(obs, 1, cond, inner.allocate<Scalar>(obs_proj_.scratch_count(1, threads)),
                        pool);
    }
    for (Index i = 0; i < task_; ++i) cond[embed_ + i] = in.task[i];
    unet_.step_embedding(ddim_.timesteps().data(), S, g, gd, rest, pool);
    for (Index s = 0; s < S; ++s)
      for (Index i = 0; i < unet_.config().global_cond_dim; ++i) g[s * gd + dsed + i] = cond[i];
    unet_.film(g, S, film_rows, rest, pool);

    for (Index i = 0; i < n; ++i) actions[i] = noise[to_size(i)];
    for (Index s = 0; s < S; ++s) {
      unet_.forward_with_film(actions, film_rows + s * unet_.film_size(), eps, rest, pool);
      ddim_.step(static_cast<int>(s), eps, actions, to_size(n));
    }
    if (!all_finite(actions, n)) {
      zero(actions, n);
      return Status::non_finite_input;
    }
    return Status::ok;
  }

  /// Workspace of unet_forward().
  [[nodiscard]] WorkspaceSize unet_workspace_size(int threads = 1) const noexcept {
    return unet_.workspace_size(threads);
  }

  /// One denoiser pass: eps [C·A] = UNet(x [C·A], timestep t, cond [global_cond_dim]) (for tests
  /// and benchmarks; forward() does not call it).
  /// @return ok, or non_finite_input (eps zeroed) for NaN/inf in x or cond or in the result.
  [[nodiscard]] Status unet_forward(const Scalar* x, int t, const Scalar* cond, Scalar* eps,
                                    Span<std::byte> workspace,
                                    ThreadPool* pool = nullptr) const noexcept {
    const Index n = chunk_size() * action_dim();
    if (!all_finite(x, n) || !all_finite(cond, unet_.config().global_cond_dim)) {
      zero(eps, n);
      return Status::non_finite_input;
    }
    unet_.forward(x, t, cond, eps, workspace, pool);
    if (!all_finite(eps, n)) {
      zero(eps, n);
      return Status::non_finite_input;
    }
    return Status::ok;
  }

  /// Floating-point operations of one denoising step: 2 × the multiply-accumulates of one
  /// UNet pass (convolutions, FiLM Linears and step encoder; norms and activations not counted).
  [[nodiscard]] double flops_per_step() const noexcept { return 2.0 * unet_.macs_per_pass(); }
  /// FLOPs of one forward(): every denoising step's UNet pass.
  [[nodiscard]] double flops() const noexcept {
    return flops_per_step() * static_cast<double>(ddim_.num_steps());
  }

  /// Bytes of all weights as stored (UNet in its precision, obs_proj in Scalar).
  [[nodiscard]] std::size_t weight_bytes() const noexcept {
    const Index dsed = unet_.config().step_embed_dim;
    const auto small = to_size(embed_ * (embed_ + lowdim_) + embed_ + 8 * dsed * dsed + 5 * dsed);
    return unet_.conv_weight_bytes() + unet_.film_weight_bytes() + small * sizeof(Scalar);
  }

  /// Bytes of weights one forward() must read from memory: the convolution weights once per
  /// step plus the FiLM weights once (the figure the memory-bandwidth comparison uses).
  [[nodiscard]] std::size_t streamed_bytes_per_forward() const noexcept {
    return unet_.conv_weight_bytes() * to_size(ddim_.num_steps()) + unet_.film_weight_bytes();
  }

 private:
  static void zero(Scalar* x, Index n) noexcept {
    if (x)
      for (Index i = 0; i < n; ++i) x[i] = Scalar(0);
  }

  nn::Linear<Scalar> obs_proj_;
  ConditionalUnet1D<Scalar> unet_;
  DdimScheduler<Scalar> ddim_;
  Index embed_ = 0, lowdim_ = 0, task_ = 0;
  WeightPrecision precision_ = WeightPrecision::full;
};

}  // namespace adapt3r::heads
