// SPDX-License-Identifier: MIT
// ProprioNormalizer: the proprioception keys' limits normalisation before the lowdim encoder
// (encoder.md §13: per key, in torch float32, before concatenation).
#pragma once

#include <cstddef>
#include <string>
#include <utility>
#include <vector>

#include "adapt3r/core/result.hpp"
#include "adapt3r/core/span.hpp"
#include "adapt3r/core/status.hpp"
#include "adapt3r/model/config_reader.hpp"
#include "adapt3r/model/normalizer.hpp"
#include "adapt3r/model/weight_store.hpp"

namespace adapt3r::encoder {

/// The normalisation of each proprio key, in config order: limits for the keys `normalizer.keys`
/// lists in limits mode, a copy otherwise (identity mode: BAKU sees raw proprioception).
/// Thread-safety: immutable after load(); normalize() is const and allocation-free.
template <class Scalar>
class ProprioNormalizer {
 public:
  ProprioNormalizer() = default;

  /// Reads `normalizer` from the root of adapt3r.config and loads `normalizer.<key>.min/max` for
  /// every listed key of `lowdim` (the model's proprio keys and widths, in config order).
  [[nodiscard]] static Result<ProprioNormalizer> load(
      model::WeightStore& ws, const model::ConfigReader& root,
      const std::vector<std::pair<std::string, std::ptrdiff_t>>& lowdim) {
    ADAPT3R_TRY(auto settings, model::NormalizerSettings::read(root));
    ProprioNormalizer n;
    n.mode_ = settings.mode;
    for (const auto& [key, width] : lowdim) {
      if (!settings.normalizes(key)) {
        n.keys_.push_back(model::Limits<Scalar>::identity(width));
        continue;
      }
      ADAPT3R_TRY(auto l, model::Limits<Scalar>::load(ws, key, 1, width));
      n.keys_.push_back(std::move(l));
    }
    return n;
  }

  [[nodiscard]] model::NormalizerMode mode() const noexcept { return mode_; }

  /// out[d] = normalise(raw[d]) with key `key_index`'s limits (model::Limits::normalize).
  /// @pre key_index < number of lowdim keys; out may alias raw.
  [[nodiscard]] Status normalize(std::size_t key_index, Span<const Scalar> raw,
                                 Scalar* out) const noexcept {
    ADAPT3R_ASSERT(key_index < keys_.size(),
                   "ProprioNormalizer::normalize: key index out of range");
    return keys_[key_index].normalize(raw, out);
  }

 private:
  model::NormalizerMode mode_ = model::NormalizerMode::identity;
  std::vector<model::Limits<Scalar>> keys_;
};

}  // namespace adapt3r::encoder
