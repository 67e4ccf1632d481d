// SPDX-License-Identifier: MIT
// ActionNormalizer: the head's chunk from the normalised action space back to actions (heads.md
// §1.2: numpy float32, per chunk position), as ChunkPolicy does before aggregation.
#pragma once

#include <cstddef>

#include "adapt3r/core/index.hpp"
#include "adapt3r/core/result.hpp"
#include "adapt3r/core/status.hpp"
#include "adapt3r/model/config_reader.hpp"
#include "adapt3r/model/normalizer.hpp"
#include "adapt3r/model/weight_store.hpp"

namespace adapt3r::policy {

/// Un-normalises [chunk, action_dim] chunks with `normalizer.actions.{min,max}` in limits mode;
/// a copy in identity mode (BAKU's tanh head emits raw actions).
/// Thread-safety: immutable after load(); unnormalize() is const and allocation-free.
template <class Scalar>
class ActionNormalizer {
 public:
  ActionNormalizer() = default;

  /// Reads `normalizer` from the root of adapt3r.config and, in limits mode, loads the action
  /// limits for chunks of `chunk` rows of `action_dim`.
  [[nodiscard]] static Result<ActionNormalizer> load(model::WeightStore& ws,
                                                     const model::ConfigReader& root,
                                                     std::ptrdiff_t chunk,
                                                     std::ptrdiff_t action_dim) {
    ADAPT3R_TRY(auto settings, model::NormalizerSettings::read(root));
    ActionNormalizer n;
    n.rows_ = to_size(chunk);
    n.mode_ = settings.mode;
    n.limits_ = model::Limits<Scalar>::identity(action_dim);
    if (n.mode_ == model::NormalizerMode::identity) return n;
    ADAPT3R_TRY(n.limits_, model::Limits<Scalar>::load(ws, "actions", chunk, action_dim));
    return n;
  }

  [[nodiscard]] model::NormalizerMode mode() const noexcept { return mode_; }

  /// x [chunk, action_dim] = unnormalise(y) (model::Limits::unnormalize). x may alias y.
  [[nodiscard]] Status unnormalize(const Scalar* y, Scalar* x) const noexcept {
    return limits_.unnormalize(y, x, rows_);
  }

 private:
  model::NormalizerMode mode_ = model::NormalizerMode::identity;
  model::Limits<Scalar> limits_;
  std::size_t rows_ = 0;
};

}  // namespace adapt3r::policy
