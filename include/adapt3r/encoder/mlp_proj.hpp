// SPDX-License-Identifier: MIT
// MLPProj: the proprioception (lowdim) encoder, Linear → ReLU → (Dropout) repeated, then Linear.
#pragma once

#include <algorithm>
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
#include "adapt3r/model/config_reader.hpp"
#include "adapt3r/model/torch_modules.hpp"
#include "adapt3r/model/weight_store.hpp"
#include "adapt3r/nn/activations.hpp"
#include "adapt3r/nn/linear.hpp"

namespace adapt3r::encoder {

/// Architecture of an MLPProj (`adapt3r/algos/utils/mlp_proj.py`).
struct MLPProjConfig {
  std::ptrdiff_t input_size = 5;     ///< Σ of the lowdim key dims, in config order
  std::ptrdiff_t output_size = 256;  ///< algo.lowdim_embed_dim
  std::ptrdiff_t hidden_size = 0;    ///< width of the hidden layers (num_layers > 1 only)
  int num_layers = 1;

  /// Reads `lowdim` (input size) and `lowdim_encoder` from the `encoder` object of adapt3r.config.
  [[nodiscard]] static Result<MLPProjConfig> read(const model::ConfigReader& encoder) {
    MLPProjConfig c;
    if (!encoder.has("lowdim")) return encoder.invalid("lowdim", "is missing");
    const io::JsonValue* list = encoder.json().find("lowdim");
    if (!list->is_array())
      return encoder.invalid("lowdim", "must be an array of {\"key\", \"dim\"} objects");
    c.input_size = 0;
    for (std::size_t i = 0; i < list->items().size(); ++i) {
      const io::JsonValue& item = list->items()[i];
      const std::string path = encoder.path() + ".lowdim[" + std::to_string(i) + "]";
      if (!item.is_object())
        return encoder.invalid("lowdim", "[" + std::to_string(i) + "] must be an object");
      model::ConfigReader r(item, path);
      ADAPT3R_TRY(auto dim, r.integer("dim", 1, 1 << 16));
      ADAPT3R_RETURN_IF_ERROR(r.string("key"));
      c.input_size += static_cast<std::ptrdiff_t>(dim);
    }
    ADAPT3R_TRY(auto le, encoder.object("lowdim_encoder"));
    ADAPT3R_TRY(auto layers, le.integer("num_layers", 1, 64));
    ADAPT3R_TRY(auto out, le.integer("output_size", 1, 1 << 16));
    c.num_layers = static_cast<int>(layers);
    c.output_size = static_cast<std::ptrdiff_t>(out);
    if (c.num_layers > 1) {
      ADAPT3R_TRY(auto hidden, le.integer("hidden_size", 1, 1 << 16));
      c.hidden_size = static_cast<std::ptrdiff_t>(hidden);
    }
    return c;
  }
};

/// y = MLPProj(x) for each row of x [rows, input_size]: with L = num_layers, the layers
/// projection.{0, 3, …, 3(L-2)} are Linear + ReLU (their Dropout is the identity at inference)
/// and projection.{3(L-1)} is the final Linear. L = 1 is a single Linear (every released config).
/// The input is the lowdim keys concatenated in config order, already normalised (encoder.md §11).
///
/// Thread-safety: immutable after load(); forward() is const, one workspace per thread.
template <class Scalar>
class MLPProj {
 public:
  using Index = std::ptrdiff_t;

  MLPProj() = default;

  /// Loads `<prefix>{0,3,…}.weight/.bias` (the authors' Sequential indices).
  [[nodiscard]] static Result<MLPProj> load(
      model::WeightStore& ws, const MLPProjConfig& cfg,
      const std::string& prefix = "encoder.lowdim_encoder.projection.") {
    if (cfg.num_layers < 1 || cfg.input_size <= 0 || cfg.output_size <= 0 ||
        (cfg.num_layers > 1 && cfg.hidden_size <= 0))
      return make_error(ErrorCode::invalid_config,
                        "MLPProj: num_layers >= 1 and positive sizes required "
                        "(hidden_size too when num_layers > 1)");
    MLPProj p;
    p.cfg_ = cfg;
    for (int i = 0; i < cfg.num_layers; ++i) {
      const Index in = i == 0 ? cfg.input_size : cfg.hidden_size;
      const Index out = i == cfg.num_layers - 1 ? cfg.output_size : cfg.hidden_size;
      ADAPT3R_TRY(auto l,
                  model::load_linear<Scalar>(ws, prefix + std::to_string(3 * i) + ".", in, out));
      p.layers_.push_back(std::move(l));
    }
    return p;
  }

  [[nodiscard]] const MLPProjConfig& config() const noexcept { return cfg_; }

  /// Returns the workspace forward() needs for up to `max_rows` rows on `threads` participants.
  [[nodiscard]] WorkspaceSize workspace_size(Index max_rows, int threads = 1) const noexcept {
    WorkspaceSize s;
    if (cfg_.num_layers > 1) {
      s.add<Scalar>(to_size(max_rows * cfg_.hidden_size));
      s.add<Scalar>(to_size(max_rows * cfg_.hidden_size));
    }
    std::size_t g = 0;
    for (const auto& l : layers_) g = std::max(g, l.scratch_count(max_rows, threads));
    s.add<Scalar>(g);
    return s;
  }

  /// y [rows, output_size] = MLPProj(x [rows, input_size]).
  /// @return ok, or non_finite_input when NaN/inf in x reached y (y is then zeros).
  /// @pre y does not alias x; workspace >= workspace_size(rows, pool threads). No allocation.
  [[nodiscard]] Status forward(const Scalar* x, Index rows, Scalar* y, Span<std::byte> workspace,
                               ThreadPool* pool = nullptr) const noexcept {
    const int threads = pool ? pool->threads() : 1;
    ADAPT3R_ASSERT(workspace.size() >= workspace_size(rows, threads).bytes(),
                   "MLPProj::forward: workspace too small");
    Arena arena(workspace);
    Scalar* buf[2] = {nullptr, nullptr};
    if (cfg_.num_layers > 1) {
      buf[0] = arena.allocate<Scalar>(to_size(rows * cfg_.hidden_size)).data();
      buf[1] = arena.allocate<Scalar>(to_size(rows * cfg_.hidden_size)).data();
    }
    std::size_t g = 0;
    for (const auto& l : layers_) g = std::max(g, l.scratch_count(rows, threads));
    const Span<Scalar> scratch = arena.allocate<Scalar>(g);
    const Scalar* in = x;
    const auto L = layers_.size();
    for (std::size_t i = 0; i < L; ++i) {
      const bool last = i + 1 == L;
      Scalar* dst = last ? y : buf[i % 2];
      layers_[i].forward(in, rows, dst, scratch, pool,
                         last ? nn::Activation::none : nn::Activation::relu);
      in = dst;
    }
    if (!finite_or_zero(y, to_size(rows * cfg_.output_size))) return Status::non_finite_input;
    return Status::ok;
  }

 private:
  MLPProjConfig cfg_;
  std::vector<nn::Linear<Scalar>> layers_;
};

}  // namespace adapt3r::encoder
