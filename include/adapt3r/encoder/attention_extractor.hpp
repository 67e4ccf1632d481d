// SPDX-License-Identifier: MIT
// AttentionExtractor: Adapt3R's attention pooling of per-point features into one perception token.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstring>
#include <string>
#include <vector>

#include "adapt3r/compute/gemm.hpp"
#include "adapt3r/compute/thread_pool.hpp"
#include "adapt3r/compute/workspace.hpp"
#include "adapt3r/config.hpp"
#include "adapt3r/core/finite.hpp"
#include "adapt3r/core/index.hpp"
#include "adapt3r/core/result.hpp"
#include "adapt3r/core/span.hpp"
#include "adapt3r/core/status.hpp"
#include "adapt3r/model/config_reader.hpp"
#include "adapt3r/model/torch_modules.hpp"
#include "adapt3r/model/weight_store.hpp"
#include "adapt3r/nn/activations.hpp"
#include "adapt3r/nn/linear.hpp"
#include "adapt3r/nn/norms.hpp"
#include "adapt3r/nn/softmax.hpp"

namespace adapt3r::encoder {

/// The layer after final_projection's Linear: `final_norm` of the authors' class.
enum class FinalNorm { none, layernorm };

/// Architecture of an AttentionExtractor (the authors' constructor arguments, plus in_channels,
/// which their encoder derives from its flags: see point_feature_channels()).
struct AttentionExtractorConfig {
  std::ptrdiff_t in_channels = 180;   ///< per-point feature width (180 at the default config)
  std::ptrdiff_t hidden_dim = 256;    ///< width of K, V and of every query
  std::ptrdiff_t num_heads = 4;       ///< number of learned queries ("heads"); divides hidden_dim
  std::ptrdiff_t out_channels = 256;  ///< perception token width (algo.embed_dim)
  bool use_layernorm = false;         ///< LayerNorm(hidden) after each hidden Linear of K/V MLPs
  FinalNorm final_norm = FinalNorm::none;

  /// Reads `extractor` and the point-feature flags from the `encoder` object of adapt3r.config.
  [[nodiscard]] static Result<AttentionExtractorConfig> read(const model::ConfigReader& encoder);
};

/// Width of the per-point feature vector the Adapt3R encoder builds (encoder.md §9):
/// (do_image + do_lang)·hidden_dim + do_pos·(nerf ? hidden_dim : 3) + 3·do_rgb.
[[nodiscard]] inline Result<std::ptrdiff_t> point_feature_channels(
    const model::ConfigReader& encoder) {
  ADAPT3R_TRY(auto d, encoder.integer("hidden_dim", 1, 1 << 16));
  ADAPT3R_TRY(auto do_image, encoder.boolean("do_image"));
  ADAPT3R_TRY(auto do_lang, encoder.boolean("do_lang"));
  ADAPT3R_TRY(auto do_pos, encoder.boolean("do_pos"));
  ADAPT3R_TRY(auto do_rgb, encoder.boolean("do_rgb"));
  ADAPT3R_TRY(auto proj, encoder.choice("xyz_proj_type", {"nerf", "none"}));
  const std::ptrdiff_t D = static_cast<std::ptrdiff_t>(d);
  return (std::ptrdiff_t(do_image) + std::ptrdiff_t(do_lang)) * D +
         (do_pos ? (proj == "nerf" ? D : 3) : 0) + (do_rgb ? 3 : 0);
}

inline Result<AttentionExtractorConfig> AttentionExtractorConfig::read(
    const model::ConfigReader& encoder) {
  AttentionExtractorConfig c;
  ADAPT3R_TRY(c.in_channels, point_feature_channels(encoder));
  ADAPT3R_TRY(auto ex, encoder.object("extractor"));
  const model::ConfigReader& e = ex;
  ADAPT3R_TRY(auto hidden, e.integer("hidden_dim", 1, 1 << 16));
  ADAPT3R_TRY(auto heads, e.integer("num_heads", 1, 1 << 12));
  ADAPT3R_TRY(auto out, e.integer("out_channels", 1, 1 << 16));
  ADAPT3R_TRY(auto ln, e.boolean("use_layernorm"));
  ADAPT3R_TRY(auto fn, e.choice("final_norm", {"none", "layernorm"}));
  if (hidden % heads != 0)
    return e.invalid("num_heads", "must divide hidden_dim (" + std::to_string(hidden) +
                                      "), as the authors' constructor asserts; got " +
                                      std::to_string(heads));
  c.hidden_dim = static_cast<std::ptrdiff_t>(hidden);
  c.num_heads = static_cast<std::ptrdiff_t>(heads);
  c.out_channels = static_cast<std::ptrdiff_t>(out);
  c.use_layernorm = ln;
  c.final_norm = fn == "layernorm" ? FinalNorm::layernorm : FinalNorm::none;
  return c;
}

/// Attention pooling as `adapt3r/algos/utils/pointnet_extractor.py::AttentionExtractor` computes it
/// (encoder.md §10), for one point cloud x [M, in_channels]:
///
///     K = K_mlp(x), V = V_mlp(x)                                  [M, hidden]
///     K_mlp = Linear(in, h) · N · ReLU · Linear(h, h) · N · ReLU · Linear(h, h) · N · ReLU · Linear(h, h)
///             (N = LayerNorm(h) if use_layernorm, else identity; V_mlp likewise, own weights)
///     s[q, m] = (query_q · K_m) / sqrt(hidden), or -inf where mask[m] is false
///     O[q, :] = Σ_m softmax_m(s[q, :]) · V_m                      [num_heads, hidden]
///     out     = final_projection(O flattened head-major: index q·hidden + d)   [out_channels]
///
/// The "heads" are num_heads independent full-width learned queries (no split of the channels).
/// The scale is folded into the queries at load (q / sqrt(hidden), computed in double and rounded
/// once): exact for hidden = 256 (a power of four), within an ulp of PyTorch's order otherwise.
///
/// Thread-safety: immutable after load(); forward() is const and may run concurrently from
/// several threads, each with its own workspace (and its own pool, or none).
template <class Scalar>
class AttentionExtractor {
 public:
  using Index = std::ptrdiff_t;

  AttentionExtractor() = default;

  /// Loads the tensors under `prefix` (the authors' names: queries, K_mlp.{0,3,6,9}, V_mlp.…,
  /// LayerNorms at K_mlp.{1,4,7} when use_layernorm, final_projection or final_projection.{0,1}).
  [[nodiscard]] static Result<AttentionExtractor> load(
      model::WeightStore& ws, const AttentionExtractorConfig& cfg,
      const std::string& prefix = "encoder.pointcloud_extractor.") {
    if (cfg.in_channels <= 0 || cfg.hidden_dim <= 0 || cfg.num_heads <= 0 || cfg.out_channels <= 0)
      return make_error(ErrorCode::invalid_config,
                        "AttentionExtractor: every dimension must be positive");
    if (cfg.hidden_dim % cfg.num_heads != 0)
      return make_error(ErrorCode::invalid_config,
                        "AttentionExtractor: num_heads " + std::to_string(cfg.num_heads) +
                            " does not divide hidden_dim " + std::to_string(cfg.hidden_dim));
    const Index in = cfg.in_channels, h = cfg.hidden_dim, nq = cfg.num_heads,
                out = cfg.out_channels;
    AttentionExtractor ex;
    ex.cfg_ = cfg;

    ADAPT3R_TRY(auto q, ws.load_vector<Scalar>(prefix + "queries", model::tensor_shape(nq, h)));
    const double scale = 1.0 / std::sqrt(static_cast<double>(h));
    for (Scalar& v : q) v = static_cast<Scalar>(static_cast<double>(v) * scale);
    ADAPT3R_TRY(ex.queries_, PackedMatrix<Scalar>::pack_a(q.data(), nq, h, h, Transpose::no));

    // K_mlp.0 and V_mlp.0 read the same x: one GEMM of width 2·hidden computes both.
    ADAPT3R_TRY(auto k0,
                model::read_layer<Scalar>(ws, prefix + "K_mlp.0.", model::tensor_shape(h, in)));
    ADAPT3R_TRY(auto v0,
                model::read_layer<Scalar>(ws, prefix + "V_mlp.0.", model::tensor_shape(h, in)));
    std::vector<Scalar> w01(k0.weight), b01(k0.bias);
    w01.insert(w01.end(), v0.weight.begin(), v0.weight.end());
    b01.insert(b01.end(), v0.bias.begin(), v0.bias.end());
    ADAPT3R_TRY(ex.layer0_,
                nn::Linear<Scalar>::create(Span<const Scalar>(w01.data(), w01.size()),
                                           Span<const Scalar>(b01.data(), b01.size()), in, 2 * h));

    const char* mlp_names[2] = {"K_mlp.", "V_mlp."};
    for (int m = 0; m < 2; ++m) {
      for (int i = 0; i < 3; ++i) {
        ADAPT3R_TRY(ex.mlp_[m][i],
                    model::load_linear<Scalar>(
                        ws, prefix + mlp_names[m] + std::to_string(3 * (i + 1)) + ".", h, h));
        if (cfg.use_layernorm) {
          ADAPT3R_TRY(ex.norm_[m][i],
                      model::load_layer_norm<Scalar>(
                          ws, prefix + mlp_names[m] + std::to_string(3 * i + 1) + ".", h));
        }
      }
    }
    const std::string fp = prefix + (cfg.final_norm == FinalNorm::layernorm ? "final_projection.0."
                                                                            : "final_projection.");
    ADAPT3R_TRY(ex.final_, model::load_linear<Scalar>(ws, fp, nq * h, out));
    if (cfg.final_norm == FinalNorm::layernorm) {
      ADAPT3R_TRY(ex.final_norm_,
                  model::load_layer_norm<Scalar>(ws, prefix + "final_projection.1.", out));
    }
    return ex;
  }

  [[nodiscard]] const AttentionExtractorConfig& config() const noexcept { return cfg_; }

  /// Returns the workspace forward() needs for clouds of up to `max_points` points on a pool of
  /// `threads` participants (1 = no pool). Allocate it once per thread (adapt3r::Workspace).
  [[nodiscard]] WorkspaceSize workspace_size(Index max_points, int threads = 1) const noexcept {
    const Index M = max_points, h = cfg_.hidden_dim, nq = cfg_.num_heads;
    const auto n = [](Index v) { return to_size(v); };
    WorkspaceSize s;
    s.add<Scalar>(n(M * 2 * h));
    for (int i = 0; i < 4; ++i) s.add<Scalar>(n(M * h));
    s.add<Scalar>(n(nq * M));
    s.add<Scalar>(n(nq * h));
    s.add<Scalar>(gemm_scratch(M, threads));
    if (threads == 2)
      for (int i = 0; i < 2; ++i) s.add<Scalar>(gemm_scratch(M, 1));
    return s;
  }

  /// Pools x [num_points, in_channels] (row-major) into out [out_channels].
  /// @param mask       num_points flags, true = the point takes part (the reference's boolean
  ///                   attention mask); nullptr = every point takes part.
  /// @param attention  nullptr, or [num_heads, num_points]: receives softmax_m(s[q, :]) per head.
  /// @return ok; fully_masked when no point takes part (O = 0 as PyTorch ≥ 2.5's math path, so
  ///         out = final_projection(0), attention rows 0; PyTorch 2.4 gives NaN); non_finite_input
  ///         when x holds NaN/inf that reached the output (out is then zeros).
  /// @pre workspace.size() >= workspace_size(num_points, pool threads). No allocation.
  [[nodiscard]] Status forward(const Scalar* x, Index num_points, const bool* mask, Scalar* out,
                               Span<std::byte> workspace, ThreadPool* pool = nullptr,
                               Scalar* attention = nullptr) const noexcept {
    const Index M = num_points, h = cfg_.hidden_dim, nq = cfg_.num_heads;
    const int threads = pool ? pool->threads() : 1;
    ADAPT3R_ASSERT(M >= 0 && (M == 0 || x != nullptr) && out != nullptr,
                   "AttentionExtractor::forward: bad arguments");
    ADAPT3R_ASSERT(workspace.size() >= workspace_size(M, threads).bytes(),
                   "AttentionExtractor::forward: workspace too small for num_points / threads");
    const auto n = [](Index v) { return to_size(v); };
    Arena arena(workspace);
    Scalar* x01 = arena.allocate<Scalar>(n(M * 2 * h)).data();
    Scalar* a[2];
    Scalar* b[2];
    for (int m = 0; m < 2; ++m) {
      a[m] = arena.allocate<Scalar>(n(M * h)).data();
      b[m] = arena.allocate<Scalar>(n(M * h)).data();
    }
    Scalar* scores = arena.allocate<Scalar>(n(nq * M)).data();
    Scalar* o = arena.allocate<Scalar>(n(nq * h)).data();
    const Span<Scalar> scratch = arena.allocate<Scalar>(gemm_scratch(M, threads));
    // On two threads the K and V chains run side by side, one per thread: two joins instead of
    // one per GEMM, and each thread keeps its own panels hot. Same bits either way (a GEMM's
    // result does not depend on its partition).
    const bool side_by_side = threads == 2;
    Span<Scalar> chain_scratch[2] = {scratch, scratch};
    if (side_by_side)
      for (auto& cs : chain_scratch) cs = arena.allocate<Scalar>(gemm_scratch(M, 1));

    const bool ln = cfg_.use_layernorm;
    // With LayerNorm the ReLU comes after the norm, so it cannot ride in the GEMM epilogue.
    const nn::Activation act = ln ? nn::Activation::none : nn::Activation::relu;
    layer0_.forward(x, M, x01, scratch, pool, act);
    // Chain m (0 = K, 1 = V): x01[:, m·h : (m+1)·h] → a → b → a.
    auto chain = [&](int m, ThreadPool* p, Span<Scalar> s) noexcept {
      if (ln) {
        for (Index r = 0; r < M; ++r) {
          Scalar* row = x01 + r * 2 * h + m * h;
          norm_[m][0].forward(row, 1, row);
          relu(row, n(h));
        }
      }
      mlp_[m][0].forward(x01 + m * h, M, a[m], s, p, act, false, 2 * h);
      if (ln) norm_relu(norm_[m][1], a[m], M);
      mlp_[m][1].forward(a[m], M, b[m], s, p, act);
      if (ln) norm_relu(norm_[m][2], b[m], M);
      mlp_[m][2].forward(b[m], M, a[m], s, p, nn::Activation::none);
    };
    if (side_by_side) {
      pool->for_each_task(
          2, [&](std::size_t m) { chain(static_cast<int>(m), nullptr, chain_scratch[m]); });
    } else {
      chain(0, pool, scratch);
      chain(1, pool, scratch);
    }
    const Scalar* kf = a[0];
    const Scalar* vf = a[1];

    const GemmEpilogue<Scalar> plain;
    Status status = Status::ok;
    if (M > 0) {
      gemm<Scalar>(queries_, M, kf, h, Transpose::yes, scores, M, plain, scratch, pool);
      status = nn::softmax_rows(scores, nq, M, M, mask, 0);
    } else {
      status = Status::fully_masked;
    }
    if (attention && M > 0) std::memcpy(attention, scores, n(nq * M) * sizeof(Scalar));
    gemm<Scalar>(nq, h, M, scores, M, Transpose::no, vf, h, Transpose::no, o, h, plain, scratch,
                 pool);
    final_.forward(o, 1, out, scratch, pool);
    if (cfg_.final_norm == FinalNorm::layernorm) final_norm_.forward(out, 1, out);
    if (!finite_or_zero(out, n(cfg_.out_channels))) return Status::non_finite_input;
    return status;
  }

 private:
  [[nodiscard]] std::size_t gemm_scratch(Index M, int threads) const noexcept {
    const Index h = cfg_.hidden_dim, nq = cfg_.num_heads;
    std::size_t s = layer0_.scratch_count(M, threads);
    for (int m = 0; m < 2; ++m)
      for (int i = 0; i < 3; ++i) s = std::max(s, mlp_[m][i].scratch_count(M, threads));
    s = std::max(s, gemm_scratch_count<Scalar>(nq, M, h, threads, true, false));
    s = std::max(s, gemm_scratch_count<Scalar>(nq, h, M, threads));
    s = std::max(s, final_.scratch_count(1, threads));
    return s;
  }
  static void relu(Scalar* x, std::size_t count) noexcept {
    for (std::size_t i = 0; i < count; ++i) x[i] = nn::relu(x[i]);
  }
  void norm_relu(const nn::LayerNorm<Scalar>& norm, Scalar* x, Index rows) const noexcept {
    norm.forward(x, rows, x);
    relu(x, to_size(rows * cfg_.hidden_dim));
  }

  AttentionExtractorConfig cfg_;
  PackedMatrix<Scalar> queries_;      // pre-scaled by 1/sqrt(hidden), [num_heads, hidden]
  nn::Linear<Scalar> layer0_;         // [K_mlp.0; V_mlp.0] fused: in -> 2·hidden
  nn::Linear<Scalar> mlp_[2][3];      // K_mlp.{3,6,9}, V_mlp.{3,6,9}
  nn::LayerNorm<Scalar> norm_[2][3];  // K_mlp.{1,4,7}, V_mlp.{1,4,7} (use_layernorm only)
  nn::Linear<Scalar> final_;
  nn::LayerNorm<Scalar> final_norm_;
};

}  // namespace adapt3r::encoder
