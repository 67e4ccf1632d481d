// SPDX-License-Identifier: MIT
// ConditionalUnet1D: Diffusion Policy's noise-prediction network (heads.md §4.2–4.3, §4.6).
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "adapt3r/compute/gemm.hpp"
#include "adapt3r/compute/thread_pool.hpp"
#include "adapt3r/compute/workspace.hpp"
#include "adapt3r/config.hpp"
#include "adapt3r/core/index.hpp"
#include "adapt3r/core/result.hpp"
#include "adapt3r/core/span.hpp"
#include "adapt3r/heads/detail/diffusion_layers.hpp"
#include "adapt3r/model/torch_modules.hpp"
#include "adapt3r/model/weight_store.hpp"
#include "adapt3r/nn/activations.hpp"
#include "adapt3r/nn/linear.hpp"
#include "adapt3r/nn/norms.hpp"

namespace adapt3r::heads {

/// Architecture of a ConditionalUnet1D. Defaults: the authors' DP (heads.md §4.1) at C = 16.
struct Unet1dConfig {
  std::ptrdiff_t input_dim = 7;          ///< A, the network action dim
  std::ptrdiff_t global_cond_dim = 512;  ///< width of cond = [obs_emb, task token]
  std::ptrdiff_t step_embed_dim = 256;   ///< diffusion_step_embed_dim (even, >= 4)
  std::vector<std::ptrdiff_t> down_dims{256, 512, 1024};
  std::ptrdiff_t kernel_size = 3;  ///< odd (padding k/2 keeps the length)
  std::ptrdiff_t n_groups = 8;     ///< GroupNorm groups; divides every down_dim
  std::ptrdiff_t horizon = 16;     ///< C, the sequence length; a multiple of 2^(levels-1)
};

/// The authors' ConditionalUnet1D for one sequence (batch 1), channels-first inside:
/// input and output are [C, A] row-major (the policy's [B, C, A] layout), transposed on the way
/// in and out. Every residual block R(in, out) is
///   h = FiLM(Mish(GN(conv_k(x)))),  y = Mish(GN(conv_k(h))) + (conv_1(x) if in ≠ out else x),
/// FiLM(h) = scale·h + bias with [scale; bias] = Linear(Mish(g)) and g = [step_emb(t), cond].
/// The down path keeps each level's output as a skip, the up path concatenates [x, skip] along
/// channels (x first) and the last level's skip is the only one never used (heads.md §4.3).
///
/// The 2·Σout FiLM rows of all blocks are one stacked GEMM (film()), so a caller that knows
/// several global features in advance (the DDIM loop: 10 timesteps, one cond) streams those
/// weights once for all of them; forward_with_film() then runs the convolutions of one pass,
/// reading each conv weight once. Each GEMM is the project's packed GEMM (multithreaded by
/// output rows when a pool is given; results do not depend on the thread count).
///
/// Thread-safety: immutable after load(); concurrent passes need distinct workspaces.
template <class Scalar>
class ConditionalUnet1D {
 public:
  using Index = std::ptrdiff_t;

  ConditionalUnet1D() = default;

  /// Loads every tensor under `prefix` by the authors' names with the shapes `cfg` implies
  /// (errors name the tensor, the expected and the actual shape).
  [[nodiscard]] static Result<ConditionalUnet1D> load(
      model::WeightStore& ws, const Unet1dConfig& cfg,
      WeightPrecision precision = WeightPrecision::full,
      const std::string& prefix = "networks.diffusion_model.net.") {
    const auto levels = static_cast<Index>(cfg.down_dims.size());
    if (cfg.input_dim <= 0 || cfg.global_cond_dim <= 0 || cfg.step_embed_dim < 4 ||
        cfg.step_embed_dim % 2 || levels < 1 || cfg.kernel_size < 1 || cfg.kernel_size % 2 == 0 ||
        cfg.n_groups < 1 || cfg.horizon < 1)
      return make_error(ErrorCode::invalid_config,
                        "ConditionalUnet1D: need input_dim > 0, global_cond_dim > 0, an even "
                        "step_embed_dim >= 4, "
                        "down_dims, an odd kernel_size, n_groups >= 1 and horizon >= 1");
    for (Index d : cfg.down_dims)
      if (d <= 0 || d % cfg.n_groups)
        return make_error(
            ErrorCode::invalid_config,
            "ConditionalUnet1D: down_dims entry " + std::to_string(d) +
                " is not a positive multiple of n_groups = " + std::to_string(cfg.n_groups));
    if (levels > static_cast<Index>(max_levels))
      return make_error(
          ErrorCode::invalid_config,
          "ConditionalUnet1D: at most " + std::to_string(max_levels) + " down_dims are supported");
    const Index multiple = Index(1) << (levels - 1);
    if (cfg.horizon % multiple)
      return make_error(ErrorCode::invalid_config,
                        "ConditionalUnet1D: chunk_size " + std::to_string(cfg.horizon) +
                            " is not a multiple of " + std::to_string(multiple) + ": with " +
                            std::to_string(levels) +
                            " down_dims the skip connections only line up for multiples of " +
                            std::to_string(multiple) +
                            " (the authors' UNet fails at the concatenation)");
    ConditionalUnet1D u;
    u.cfg_ = cfg;
    const Index dsed = cfg.step_embed_dim, gdim = dsed + cfg.global_cond_dim;
    ADAPT3R_TRY(auto l1, model::load_linear<Scalar>(ws, prefix + "diffusion_step_encoder.1.", dsed,
                                                    4 * dsed));
    ADAPT3R_TRY(auto l2, model::load_linear<Scalar>(ws, prefix + "diffusion_step_encoder.3.",
                                                    4 * dsed, dsed));
    u.step1_ = std::move(l1);
    u.step2_ = std::move(l2);

    std::vector<Scalar> film_w, film_b;  // the blocks' FiLM Linears stacked in execution order
    auto block = [&](const std::string& p, Index in, Index out) -> VoidResult {
      ADAPT3R_TRY(auto b, load_block(ws, p, in, out, cfg, precision, gdim, film_w, film_b));
      u.blocks_.push_back(std::move(b));
      return Ok{};
    };
    std::vector<Index> dims{cfg.input_dim};
    dims.insert(dims.end(), cfg.down_dims.begin(), cfg.down_dims.end());
    for (Index k = 0; k < levels; ++k) {
      const std::string p = prefix + "down_modules." + std::to_string(k) + ".";
      ADAPT3R_RETURN_IF_ERROR(block(p + "0.", dims[to_size(k)], dims[to_size(k + 1)]));
      ADAPT3R_RETURN_IF_ERROR(block(p + "1.", dims[to_size(k + 1)], dims[to_size(k + 1)]));
      if (k + 1 < levels) {
        ADAPT3R_TRY(auto d, load_conv(ws, p + "2.conv.", dims[to_size(k + 1)], dims[to_size(k + 1)],
                                      3, 2, 1, precision));
        u.down_.push_back(std::move(d));
      }
    }
    const Index mid = cfg.down_dims.back();
    for (int m = 0; m < 2; ++m) {
      ADAPT3R_RETURN_IF_ERROR(block(prefix + "mid_modules." + std::to_string(m) + ".", mid, mid));
    }
    for (Index j = 0; j + 1 < levels; ++j) {
      const Index out = dims[to_size(levels - j)];     // d_{L-1-j}: x and the skip
      const Index in = dims[to_size(levels - 1 - j)];  // d_{L-2-j}
      const std::string p = prefix + "up_modules." + std::to_string(j) + ".";
      ADAPT3R_RETURN_IF_ERROR(block(p + "0.", 2 * out, in));
      ADAPT3R_RETURN_IF_ERROR(block(p + "1.", in, in));
      ADAPT3R_TRY(auto l,
                  model::read_layer<Scalar>(ws, p + "2.conv.", model::tensor_shape(in, in, 4)));
      ADAPT3R_TRY(auto c, detail::DiffusionConvTranspose1d<Scalar>::create(
                              l.weight, std::move(l.bias), in, in, 4, 2, 1, precision));
      u.up_.push_back(std::move(c));
    }
    const Index d0 = cfg.down_dims.front();
    ADAPT3R_TRY(u.final_conv_, load_conv(ws, prefix + "final_conv.0.block.0.", d0, d0,
                                         cfg.kernel_size, 1, cfg.kernel_size / 2, precision));
    ADAPT3R_TRY(u.final_gn_, model::load_group_norm<Scalar>(ws, prefix + "final_conv.0.block.1.",
                                                            d0, cfg.n_groups));
    ADAPT3R_TRY(u.final_out_,
                load_conv(ws, prefix + "final_conv.1.", d0, cfg.input_dim, 1, 1, 0, precision));

    u.film_size_ = static_cast<Index>(film_b.size());
    ADAPT3R_TRY(u.film_, detail::PackedWeights<Scalar>::create(film_w.data(), u.film_size_, gdim,
                                                               gdim, Transpose::no, precision));
    u.film_bias_ = std::move(film_b);
    u.plan();
    return u;
  }

  [[nodiscard]] const Unet1dConfig& config() const noexcept { return cfg_; }
  /// Width of the global feature g = [step_emb(t), cond].
  [[nodiscard]] Index global_feature_dim() const noexcept {
    return cfg_.step_embed_dim + cfg_.global_cond_dim;
  }
  /// Rows of the stacked FiLM output (2·out summed over the blocks).
  [[nodiscard]] Index film_size() const noexcept { return film_size_; }

  /// Workspace of step_embedding() for `rows` timesteps.
  [[nodiscard]] WorkspaceSize step_embedding_workspace_size(Index rows,
                                                            int threads) const noexcept {
    WorkspaceSize s;
    s.add<Scalar>(to_size(rows * cfg_.step_embed_dim));
    s.add<Scalar>(to_size(rows * 4 * cfg_.step_embed_dim));
    s.add<Scalar>(
        std::max(step1_.scratch_count(rows, threads), step2_.scratch_count(rows, threads)));
    return s;
  }

  /// out[r, 0:dsed] (rows `ld` apart) = Linear(Mish(Linear(SinusoidalPosEmb(t[r])))). The
  /// sinusoid follows PyTorch's Scalar arithmetic: f_j = exp(j·(−ln(10⁴)/(h−1))), arg = t·f_j,
  /// [sin(arg_0..h−1), cos(arg_0..h−1)] (sin block first), each step rounded to Scalar.
  void step_embedding(const int* t, Index rows, Scalar* out, Index ld, Span<std::byte> workspace,
                      ThreadPool* pool) const noexcept {
    const int threads = pool ? pool->threads() : 1;
    ADAPT3R_ASSERT(workspace.size() >= step_embedding_workspace_size(rows, threads).bytes(),
                   "ConditionalUnet1D::step_embedding: workspace too small");
    Arena arena(workspace);
    const Index dsed = cfg_.step_embed_dim, half = dsed / 2;
    Scalar* sin_cos = arena.allocate<Scalar>(to_size(rows * dsed)).data();
    Scalar* hidden = arena.allocate<Scalar>(to_size(rows * 4 * dsed)).data();
    const Span<Scalar> scratch = arena.allocate<Scalar>(
        std::max(step1_.scratch_count(rows, threads), step2_.scratch_count(rows, threads)));
    const double c = std::log(10000.0) / static_cast<double>(half - 1);
    for (Index r = 0; r < rows; ++r) {
      for (Index j = 0; j < half; ++j) {
        const Scalar a = static_cast<Scalar>(j) * static_cast<Scalar>(-c);
        const auto f = static_cast<Scalar>(std::exp(static_cast<double>(a)));
        const Scalar arg = static_cast<Scalar>(t[r]) * f;
        sin_cos[r * dsed + j] = static_cast<Scalar>(std::sin(static_cast<double>(arg)));
        sin_cos[r * dsed + half + j] = static_cast<Scalar>(std::cos(static_cast<double>(arg)));
      }
    }
    step1_.forward(sin_cos, rows, hidden, scratch, pool, nn::Activation::mish);
    step2_.forward(hidden, rows, sin_cos, scratch, pool);
    for (Index r = 0; r < rows; ++r)
      for (Index j = 0; j < dsed; ++j) out[r * ld + j] = sin_cos[r * dsed + j];
  }

  /// Workspace of film() for `rows` global features.
  [[nodiscard]] WorkspaceSize film_workspace_size(Index rows, int /*threads*/) const noexcept {
    WorkspaceSize s;
    s.add<Scalar>(film_.scratch_count(rows));
    s.add<Scalar>(to_size(film_size_ * rows));
    return s;
  }

  /// film_rows [rows, film_size()] (row r for global feature r) = the stacked FiLM Linears
  /// applied to Mish(g [rows, global_feature_dim()]). Row-major, so that a pass reads its blocks'
  /// scales and biases in order: read with a stride of `rows`, between the weight streams, those
  /// loads were the hottest instructions of the GroupNorm's post in perf.
  void film(const Scalar* g, Index rows, Scalar* film_rows, Span<std::byte> workspace,
            ThreadPool* pool) const noexcept {
    const int threads = pool ? pool->threads() : 1;
    ADAPT3R_ASSERT(workspace.size() >= film_workspace_size(rows, threads).bytes(),
                   "ConditionalUnet1D::film: workspace too small");
    Arena arena(workspace);
    const Index gd = global_feature_dim(), ld = detail::PackedWeights<Scalar>::ldb(rows);
    Scalar* b =
        arena.allocate<Scalar>(film_.scratch_count(rows)).data();  // B[k][r] = Mish(g[r, k])
    for (Index k = 0; k < gd; ++k)
      for (Index r = 0; r < ld; ++r) b[k * ld + r] = r < rows ? nn::mish(g[r * gd + k]) : Scalar(0);
    Scalar* film_t = arena.allocate<Scalar>(to_size(film_size_ * rows)).data();
    GemmEpilogue<Scalar> epi;
    epi.row_bias = film_bias_.data();
    film_.run(rows, b, film_t, rows, epi, pool);
    for (Index r = 0; r < rows; ++r)
      for (Index i = 0; i < film_size_; ++i) film_rows[r * film_size_ + i] = film_t[i * rows + r];
  }

  /// Workspace of forward_with_film().
  [[nodiscard]] WorkspaceSize pass_workspace_size(int threads) const noexcept {
    WorkspaceSize s;
    for (int i = 0; i < 3; ++i) s.add<Scalar>(max_act_);
    for (const auto& sk : skip_elems_) s.add<Scalar>(sk);
    s.add<Scalar>(max_scratch(threads));
    return s;
  }

  /// eps [C, A] = UNet(x [C, A]) using one row of film() (film_size() values).
  /// @pre eps does not alias x. No allocation; non-finite values propagate (the caller checks).
  void forward_with_film(const Scalar* x, const Scalar* film_row, Scalar* eps,
                         Span<std::byte> workspace, ThreadPool* pool) const noexcept {
    const int threads = pool ? pool->threads() : 1;
    ADAPT3R_ASSERT(workspace.size() >= pass_workspace_size(threads).bytes(),
                   "ConditionalUnet1D::forward_with_film: workspace too small");
    Arena arena(workspace);
    Scalar* buf[3];
    for (auto& b : buf) b = arena.allocate<Scalar>(max_act_).data();
    Scalar* skips[max_levels] = {};
    for (std::size_t k = 0; k < skip_elems_.size(); ++k)
      skips[k] = arena.allocate<Scalar>(skip_elems_[k]).data();
    const Span<Scalar> scratch = arena.allocate<Scalar>(max_scratch(threads));
    // A buffer of the three that is neither `a` nor `b` (the skips live outside them).
    auto free_buf = [&buf](const Scalar* a, const Scalar* b = nullptr) {
      return buf[0] != a && buf[0] != b ? buf[0] : buf[1] != a && buf[1] != b ? buf[1] : buf[2];
    };

    const Index A = cfg_.input_dim, C = cfg_.horizon,
                levels = static_cast<Index>(cfg_.down_dims.size());
    Scalar* cur = buf[0];
    for (Index t = 0; t < C; ++t)
      for (Index a = 0; a < A; ++a) cur[a * C + t] = x[t * A + a];
    std::size_t bi = 0;
    Index T = C;
    for (Index k = 0; k < levels; ++k) {
      Scalar* y1 = free_buf(cur);
      run_block(blocks_[bi++], cur, T, y1, free_buf(cur, y1), film_row, scratch, pool);
      Scalar* dst = k >= 1 ? skips[k - 1] : free_buf(y1);  // level 0's output is not a used skip
      run_block(blocks_[bi++], y1, T, dst, free_buf(y1, dst), film_row, scratch, pool);
      if (k + 1 < levels) {
        const auto& down = down_[to_size(k)];
        Scalar* next = free_buf(dst);
        down.forward(dst, T, next, scratch, pool);
        T = down.out_length(T);
        cur = next;
      } else {
        cur = dst;
      }
    }
    for (int m = 0; m < 2; ++m) {
      Scalar* y = free_buf(cur);
      run_block(blocks_[bi++], cur, T, y, free_buf(cur, y), film_row, scratch, pool);
      cur = y;
    }
    for (Index j = 0; j + 1 < levels; ++j) {
      const Index level = levels - 1 - j;
      const Index d = cfg_.down_dims[to_size(level)];
      const Scalar* skip = skips[level - 1];
      Scalar* cat = free_buf(cur);
      const Index n = d * T;
      for (Index i = 0; i < n; ++i) cat[i] = cur[i];  // x first, then the skip (torch.cat order)
      for (Index i = 0; i < n; ++i) cat[n + i] = skip[i];
      Scalar* y1 = free_buf(cat);
      run_block(blocks_[bi++], cat, T, y1, free_buf(cat, y1), film_row, scratch, pool);
      Scalar* y2 = free_buf(y1);
      run_block(blocks_[bi++], y1, T, y2, free_buf(y1, y2), film_row, scratch, pool);
      const auto& up = up_[to_size(j)];
      Scalar* next = free_buf(y2);
      up.forward(y2, T, next, scratch, pool);
      T = up.out_length(T);
      cur = next;
    }
    Scalar* y = free_buf(cur);
    final_conv_.forward(cur, T, y, scratch, pool);
    norm_then(final_gn_, y, cfg_.down_dims.front(), T, pool,
              [T](Index c0, Index c1, Scalar* v) { nn::mish_in_place(v, to_size((c1 - c0) * T)); });
    Scalar* out = free_buf(y);
    final_out_.forward(y, T, out, scratch, pool);
    for (Index t = 0; t < C; ++t)
      for (Index a = 0; a < A; ++a) eps[t * A + a] = out[a * C + t];
  }

  /// Workspace of forward() (one pass with its own step embedding and FiLM).
  [[nodiscard]] WorkspaceSize workspace_size(int threads) const noexcept {
    WorkspaceSize s;
    s.add<Scalar>(to_size(global_feature_dim()));
    s.add<Scalar>(to_size(film_size_));
    WorkspaceSize inner = step_embedding_workspace_size(1, threads);
    inner.max(film_workspace_size(1, threads)).max(pass_workspace_size(threads));
    s.add(inner);
    return s;
  }

  /// eps [C, A] = UNet(x [C, A], timestep t, cond [global_cond_dim]): one denoiser pass.
  /// @pre eps does not alias x; workspace >= workspace_size(threads). No allocation.
  void forward(const Scalar* x, int t, const Scalar* cond, Scalar* eps, Span<std::byte> workspace,
               ThreadPool* pool = nullptr) const noexcept {
    const int threads = pool ? pool->threads() : 1;
    ADAPT3R_ASSERT(workspace.size() >= workspace_size(threads).bytes(),
                   "ConditionalUnet1D::forward: workspace too small");
    Arena arena(workspace);
    const Index gd = global_feature_dim();
    Scalar* g = arena.allocate<Scalar>(to_size(gd)).data();
    Scalar* film_row = arena.allocate<Scalar>(to_size(film_size_)).data();
    const std::size_t mark = arena.mark();
    const Span<std::byte> rest =
        workspace.subspan(align_workspace(mark), workspace.size() - align_workspace(mark));
    step_embedding(&t, 1, g, gd, rest, pool);
    for (Index i = 0; i < cfg_.global_cond_dim; ++i) g[cfg_.step_embed_dim + i] = cond[i];
    film(g, 1, film_row, rest, pool);
    forward_with_film(x, film_row, eps, rest, pool);
  }

  /// Multiply-accumulates of one pass (convolutions and FiLM; GroupNorm/Mish not counted).
  [[nodiscard]] double macs_per_pass() const noexcept {
    double m = static_cast<double>(film_size_) * static_cast<double>(global_feature_dim());
    const double dsed = static_cast<double>(cfg_.step_embed_dim);
    m += 2 * dsed * 4 * dsed;
    for_each_convolution([&](const auto& conv, Index T) { m += conv.macs(T); });
    return m;
  }

  /// Bytes of the convolution weights one pass streams (the FiLM rows excluded).
  [[nodiscard]] std::size_t conv_weight_bytes() const noexcept {
    std::size_t b = 0;
    for_each_convolution([&](const auto& conv, Index) { b += conv.weight_bytes(); });
    return b;
  }
  /// Bytes of the stacked FiLM weights (streamed once per film() call).
  [[nodiscard]] std::size_t film_weight_bytes() const noexcept {
    return film_.bytes() + film_bias_.size() * sizeof(Scalar);
  }

  /// Calls f(conv, T_in) for every convolution of one pass, in execution order, with the length of
  /// its input (conv: a detail::DiffusionConv1d or detail::DiffusionConvTranspose1d). For
  /// accounting and benchmarks: bench_diffusion times the convolutions alone through it.
  template <class F>
  void for_each_convolution(F&& f) const {
    const Index levels = static_cast<Index>(cfg_.down_dims.size());
    Index T = cfg_.horizon;
    std::size_t bi = 0;
    auto block = [&](const Block& b) {
      f(b.conv0, T);
      f(b.conv1, T);
      if (b.has_residual) f(b.residual, T);
    };
    for (Index k = 0; k < levels; ++k) {
      block(blocks_[bi++]);
      block(blocks_[bi++]);
      if (k + 1 < levels) {
        f(down_[to_size(k)], T);
        T = down_[to_size(k)].out_length(T);
      }
    }
    block(blocks_[bi++]);
    block(blocks_[bi++]);
    for (Index j = 0; j + 1 < levels; ++j) {
      block(blocks_[bi++]);
      block(blocks_[bi++]);
      f(up_[to_size(j)], T);
      T = up_[to_size(j)].out_length(T);
    }
    f(final_conv_, T);
    f(final_out_, T);
  }

 private:
  static constexpr std::size_t max_levels = 16;

  struct Block {
    detail::DiffusionConv1d<Scalar> conv0, conv1, residual;
    nn::GroupNorm<Scalar> gn0, gn1;
    Index in = 0, out = 0, film_offset = 0;
    bool has_residual = false;
  };

  static Result<detail::DiffusionConv1d<Scalar>> load_conv(model::WeightStore& ws,
                                                           const std::string& p, Index in,
                                                           Index out, Index k, Index stride,
                                                           Index pad, WeightPrecision precision) {
    ADAPT3R_TRY(auto l, model::read_layer<Scalar>(ws, p, model::tensor_shape(out, in, k)));
    return detail::DiffusionConv1d<Scalar>::create(l.weight, std::move(l.bias), in, out, k, stride,
                                                   pad, precision);
  }

  static Result<Block> load_block(model::WeightStore& ws, const std::string& p, Index in, Index out,
                                  const Unet1dConfig& cfg, WeightPrecision precision, Index gdim,
                                  std::vector<Scalar>& film_w, std::vector<Scalar>& film_b) {
    Block b;
    b.in = in;
    b.out = out;
    const Index k = cfg.kernel_size;
    ADAPT3R_TRY(b.conv0, load_conv(ws, p + "blocks.0.block.0.", in, out, k, 1, k / 2, precision));
    ADAPT3R_TRY(b.gn0,
                model::load_group_norm<Scalar>(ws, p + "blocks.0.block.1.", out, cfg.n_groups));
    ADAPT3R_TRY(b.conv1, load_conv(ws, p + "blocks.1.block.0.", out, out, k, 1, k / 2, precision));
    ADAPT3R_TRY(b.gn1,
                model::load_group_norm<Scalar>(ws, p + "blocks.1.block.1.", out, cfg.n_groups));
    ADAPT3R_TRY(auto film, model::read_layer<Scalar>(ws, p + "cond_encoder.1.",
                                                     model::tensor_shape(2 * out, gdim)));
    b.film_offset = static_cast<Index>(film_b.size());
    film_w.insert(film_w.end(), film.weight.begin(), film.weight.end());
    film_b.insert(film_b.end(), film.bias.begin(), film.bias.end());
    if (in != out) {
      ADAPT3R_TRY(b.residual, load_conv(ws, p + "residual_conv.", in, out, 1, 1, 0, precision));
      b.has_residual = true;
    }
    return b;
  }

  // Sizes the activation buffers (the largest [channels, T] tensor, concatenations included)
  // and the skips of levels 1..L-1.
  void plan() {
    const Index levels = static_cast<Index>(cfg_.down_dims.size());
    Index T = cfg_.horizon;
    std::size_t m = to_size(cfg_.input_dim * T);
    auto grow = [&m](Index n) { m = std::max(m, to_size(n)); };
    skip_elems_.clear();
    for (Index k = 0; k < levels; ++k) {
      const Index d = cfg_.down_dims[to_size(k)];
      grow(d * T);
      if (k >= 1) skip_elems_.push_back(to_size(d * T));
      if (k + 1 < levels) {
        T = down_[to_size(k)].out_length(T);
        grow(d * T);
      }
    }
    for (Index j = 0; j + 1 < levels; ++j) {
      const Index level = levels - 1 - j;
      const Index d = cfg_.down_dims[to_size(level)];
      const Index in = cfg_.down_dims[to_size(level - 1)];
      grow(2 * d * T);
      grow(in * T);
      T = up_[to_size(j)].out_length(T);
      grow(in * T);
    }
    grow(cfg_.down_dims.front() * T);
    max_act_ = m;
  }

  [[nodiscard]] std::size_t max_scratch(int threads) const noexcept {
    std::size_t m = 0;
    for_each_convolution(
        [&](const auto& conv, Index T) { m = std::max(m, conv.scratch_count(T, threads)); });
    return m;
  }

  void run_block(const Block& b, const Scalar* x, Index T, Scalar* y, Scalar* h,
                 const Scalar* film_row, Span<Scalar> scratch, ThreadPool* pool) const noexcept {
    const Index out = b.out;
    b.conv0.forward(x, T, h, scratch, pool);
    norm_then(b.gn0, h, out, T, pool, [&](Index c0, Index c1, Scalar* v) {
      nn::mish_in_place(v, to_size((c1 - c0) * T));
      for (Index c = c0; c < c1; ++c) {
        const Scalar scale = film_row[b.film_offset + c], bias = film_row[b.film_offset + out + c];
        Scalar* hc = v + (c - c0) * T;
        for (Index t = 0; t < T; ++t) hc[t] = scale * hc[t] + bias;
      }
    });
    b.conv1.forward(h, T, y, scratch, pool);
    const bool add_x = !b.has_residual;
    norm_then(b.gn1, y, out, T, pool, [&](Index c0, Index c1, Scalar* v) {
      const auto n = to_size((c1 - c0) * T);
      nn::mish_in_place(v, n);
      if (add_x) {  // a loop of its own: Mish is rounded before x is added, as before
        const Scalar* xg = x + c0 * T;
        for (std::size_t i = 0; i < n; ++i) v[i] += xg[i];
      }
    });
    if (b.has_residual) b.residual.forward(x, T, y, scratch, pool, true);
  }

  /// GroupNorm `gn` of v [C, T] in place, then post(c0, c1, v + c0·T) per group, split by groups
  /// over the pool where a dispatch (~1 µs) is small against the work (~10 ns per element of
  /// Mish). Every part, on any thread count, runs the one compiled copy in norm_groups, so the
  /// bits cannot depend on the split even where the compiler contracts a·b + c into FMAs.
  template <class Post>
  static void norm_then(const nn::GroupNorm<Scalar>& gn, Scalar* v, Index C, Index T,
                        ThreadPool* pool, const Post& post) noexcept {
    if (pool != nullptr && pool->threads() > 1 && to_size(C * T) >= nn::kParallelActivationMin) {
      pool->parallel_for(to_size(gn.groups()), [&](std::size_t g0, std::size_t g1) {
        norm_groups(gn, v, T, static_cast<Index>(g0), static_cast<Index>(g1), post);
      });
    } else {
      norm_groups(gn, v, T, 0, gn.groups(), post);
    }
  }

  template <class Post>
  ADAPT3R_NOINLINE static void norm_groups(const nn::GroupNorm<Scalar>& gn, Scalar* v, Index T,
                                           Index g0, Index g1, const Post& post) noexcept {
    gn.forward_groups(v, T, v, g0, g1, post);
  }

  Unet1dConfig cfg_;
  nn::Linear<Scalar> step1_, step2_;
  std::vector<Block> blocks_;  // down (2 per level), mid (2), up (2 per level), in execution order
  std::vector<detail::DiffusionConv1d<Scalar>> down_;
  std::vector<detail::DiffusionConvTranspose1d<Scalar>> up_;
  detail::DiffusionConv1d<Scalar> final_conv_, final_out_;
  nn::GroupNorm<Scalar> final_gn_;
  detail::PackedWeights<Scalar> film_;
  std::vector<Scalar> film_bias_;
  Index film_size_ = 0;
  std::size_t max_act_ = 0;
  std::vector<std::size_t> skip_elems_;
};

}  // namespace adapt3r::heads
