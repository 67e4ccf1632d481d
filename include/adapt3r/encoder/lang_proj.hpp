// SPDX-License-Identifier: MIT
// LangProj: the encoder's projection of the task token to the per-point language feature.
#pragma once

#include <cstddef>
#include <cstring>
#include <string>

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
#include "adapt3r/nn/linear.hpp"

namespace adapt3r::encoder {

/// `Adapt3REncoder.lang_proj`: nn.Linear(lang_embed_dim, hidden_dim), or nn.Identity (no
/// tensors) when the two widths are equal, as the authors' constructor decides.
template <class Scalar>
class LangProj {
 public:
  using Index = std::ptrdiff_t;

  LangProj() = default;

  /// Loads `<prefix>weight` [hidden_dim, lang_embed_dim] and `.bias` unless the widths are equal.
  [[nodiscard]] static Result<LangProj> load(model::WeightStore& ws, Index lang_embed_dim,
                                             Index hidden_dim,
                                             const std::string& prefix = "encoder.lang_proj.") {
    if (lang_embed_dim <= 0 || hidden_dim <= 0)
      return make_error(ErrorCode::invalid_config, "LangProj: widths must be positive");
    LangProj p;
    p.in_ = lang_embed_dim;
    p.out_ = hidden_dim;
    if (lang_embed_dim != hidden_dim) {
      ADAPT3R_TRY(p.linear_, model::load_linear<Scalar>(ws, prefix, lang_embed_dim, hidden_dim));
      p.identity_ = false;
    }
    return p;
  }

  /// Reads lang_embed_dim and hidden_dim from the `encoder` object of adapt3r.config, then loads.
  [[nodiscard]] static Result<LangProj> load(model::WeightStore& ws,
                                             const model::ConfigReader& encoder,
                                             const std::string& prefix = "encoder.lang_proj.") {
    ADAPT3R_TRY(auto l, encoder.integer("lang_embed_dim", 1, 1 << 16));
    ADAPT3R_TRY(auto h, encoder.integer("hidden_dim", 1, 1 << 16));
    return load(ws, l, h, prefix);
  }

  [[nodiscard]] bool is_identity() const noexcept { return identity_; }
  [[nodiscard]] Index in_features() const noexcept { return in_; }
  [[nodiscard]] Index out_features() const noexcept { return out_; }

  [[nodiscard]] WorkspaceSize workspace_size(int threads = 1) const noexcept {
    WorkspaceSize s;
    if (!identity_) s.add<Scalar>(linear_.scratch_count(1, threads));
    return s;
  }

  /// out [hidden_dim] = lang_proj(t [lang_embed_dim]).
  /// @return ok, or non_finite_input (out zeros) when NaN/inf in t reached out. No allocation.
  /// @pre out does not alias t.
  [[nodiscard]] Status forward(const Scalar* t, Scalar* out, Span<std::byte> workspace,
                               ThreadPool* pool = nullptr) const noexcept {
    const auto d = to_size(out_);
    if (identity_) {
      std::memcpy(out, t, d * sizeof(Scalar));
    } else {
      const int threads = pool ? pool->threads() : 1;
      ADAPT3R_ASSERT(workspace.size() >= workspace_size(threads).bytes(),
                     "LangProj::forward: workspace too small");
      Arena arena(workspace);
      linear_.forward(t, 1, out, arena.allocate<Scalar>(linear_.scratch_count(1, threads)), pool);
    }
    return finite_or_zero(out, d) ? Status::ok : Status::non_finite_input;
  }

 private:
  nn::Linear<Scalar> linear_;
  Index in_ = 0, out_ = 0;
  bool identity_ = true;
};

}  // namespace adapt3r::encoder
