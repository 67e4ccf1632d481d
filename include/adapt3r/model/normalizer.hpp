// SPDX-License-Identifier: MIT
// Normalizer: the authors' limits/identity normalisation of proprioception and actions, with the
// statistics the exporter stores as `normalizer.<key>.{min,max}` (docs/model_format.md §2.3, §3.4).
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include "adapt3r/config.hpp"
#include "adapt3r/core/finite.hpp"
#include "adapt3r/core/result.hpp"
#include "adapt3r/core/span.hpp"
#include "adapt3r/core/status.hpp"
#include "adapt3r/model/config_reader.hpp"
#include "adapt3r/model/weight_store.hpp"

namespace adapt3r::model {

/// `normalizer.mode`.
enum class NormalizerMode { identity, limits };

/// The authors' Normalizer at inference (encoder.md §13, heads.md §1.2), limits range [-1, 1]:
///
///     normalise:    y = ((x - min) * 2) / (max - min) + (-1),   y = 0 where max == min
///     unnormalise:  x = ((y - (-1)) * (max - min)) / 2 + min    (no equal-limits guard)
///
/// each evaluated in Scalar in exactly this order and never contracted into FMAs, so float
/// results equal PyTorch's (normalise, torch float32) and numpy's (unnormalise, float32) bit for
/// bit. Identity mode (BAKU) leaves both unchanged. Statistics broadcast numpy-style: lowdim
/// limits are [1, d] (or [d]); action limits are [chunk, action_dim], one row per chunk position
/// (or [1, action_dim] / [action_dim], shared by every position).
///
/// Limits that load make both maps finite and meaningful: every `min <= max`, every span
/// `max - min` finite in Scalar, and every non-zero span normal (a subnormal span divides a unit
/// difference to inf). A file that breaks any of these is refused at load, naming the tensors,
/// the index and the values; statistics of real data (a min and a max over samples) always meet
/// them. A finite input far outside the limits can still overflow: both maps then return
/// `non_finite_output` with zeros, never inf.
///
/// Thread-safety: immutable after load(); the methods are const and allocation-free.
template <class Scalar>
class Normalizer {
 public:
  Normalizer() = default;

  /// Reads `normalizer` from the root of adapt3r.config and, in limits mode, loads
  /// `normalizer.<key>.min/max` for "actions" and every listed lowdim key.
  /// @param lowdim       the model's proprio keys and widths, in config order
  /// @param chunk, action_dim  the head's action chunk shape
  [[nodiscard]] static Result<Normalizer> load(WeightStore& ws, const ConfigReader& root,
                                               const std::vector<std::pair<std::string, std::ptrdiff_t>>& lowdim,
                                               std::ptrdiff_t chunk, std::ptrdiff_t action_dim) {
    auto cfg = root.object("normalizer");
    if (!cfg) return cfg.error();
    auto mode = cfg.value().choice("mode", {"identity", "limits"});
    if (!mode) return mode.error();
    Normalizer n;
    n.chunk_ = chunk;
    n.action_dim_ = action_dim;
    n.lowdim_.resize(lowdim.size());
    if (mode.value() == "identity") return n;
    n.mode_ = NormalizerMode::limits;
    for (const auto& [bound, expected] : {std::pair<const char*, double>{"output_min", -1.0}, {"output_max", 1.0}}) {
      if (!cfg.value().has(bound)) continue;
      auto v = cfg.value().number(bound);
      if (!v) return v.error();
      if (v.value() != expected)
        return cfg.value().invalid(bound, "must be " + std::to_string(static_cast<int>(expected)) +
                                              " (the only limits range the runtime implements)");
    }
    auto keys = cfg.value().strings("keys");
    if (!keys) return keys.error();
    const auto listed = [&](const std::string& k) {
      for (const auto& key : keys.value())
        if (key == k) return true;
      return false;
    };
    if (!listed("actions")) return cfg.value().invalid("keys", "limits mode needs \"actions\" among the keys");
    auto a = load_limits(ws, "actions", chunk, action_dim);
    if (!a) return a.error();
    n.actions_ = std::move(a).value();
    for (std::size_t i = 0; i < lowdim.size(); ++i) {
      if (!listed(lowdim[i].first)) continue;
      auto l = load_limits(ws, lowdim[i].first, 1, lowdim[i].second);
      if (!l) return l.error();
      n.lowdim_[i] = std::move(l).value();
    }
    return n;
  }

  [[nodiscard]] NormalizerMode mode() const noexcept { return mode_; }

  /// out[d] = normalise(raw[d]) with lowdim key `key_index`'s limits (a copy when that key is
  /// not normalised or in identity mode). @pre key_index < number of lowdim keys; out may alias raw.
  /// @return ok; invalid_argument (raw's length is not the key's width; out untouched);
  ///   non_finite_input (a raw value is NaN/inf) or non_finite_output (a finite value so far
  ///   outside the limits that it overflows), both with every out[d] = 0.
  [[nodiscard]] ADAPT3R_NO_FP_CONTRACT Status normalize_lowdim(std::size_t key_index, Span<const Scalar> raw,
                                                               Scalar* out) const noexcept {
    ADAPT3R_FP_CONTRACT_OFF_SCOPE
    ADAPT3R_ASSERT(key_index < lowdim_.size(), "Normalizer::normalize_lowdim: key index out of range");
    const Limits& l = lowdim_[key_index];
    if (!l.min.empty() && raw.size() != l.min.size()) return Status::invalid_argument;
    if (!all_finite(raw)) {
      std::fill_n(out, raw.size(), Scalar(0));
      return Status::non_finite_input;
    }
    for (std::size_t i = 0; i < raw.size(); ++i) {
      const Scalar x = raw[i];
      if (l.min.empty()) {
        out[i] = x;
        continue;
      }
      const Scalar lo = l.min[i], hi = l.max[i];
      out[i] = hi == lo ? Scalar(0) : ((x - lo) * Scalar(2)) / (hi - lo) + Scalar(-1);
    }
    return finite_or_zero(out, raw.size()) ? Status::ok : Status::non_finite_output;
  }

  /// x [chunk, action_dim] = unnormalise(y), row r with chunk position r's limits.
  /// x may alias y. Identity mode copies.
  /// @return ok; non_finite_input (a y value is NaN/inf) or non_finite_output (a finite y so
  ///   large that the affine map overflows), both with every x = 0.
  [[nodiscard]] ADAPT3R_NO_FP_CONTRACT Status unnormalize_actions(const Scalar* y, Scalar* x) const noexcept {
    ADAPT3R_FP_CONTRACT_OFF_SCOPE
    const auto C = static_cast<std::size_t>(chunk_), A = static_cast<std::size_t>(action_dim_);
    if (!all_finite(y, C * A)) {
      std::fill_n(x, C * A, Scalar(0));
      return Status::non_finite_input;
    }
    for (std::size_t r = 0; r < C; ++r) {
      for (std::size_t a = 0; a < A; ++a) {
        const std::size_t i = r * A + a;
        if (actions_.min.empty()) {
          x[i] = y[i];
          continue;
        }
        const std::size_t s = (actions_.rows == 1 ? 0 : r) * A + a;
        const Scalar lo = actions_.min[s], hi = actions_.max[s];
        x[i] = ((y[i] - Scalar(-1)) * (hi - lo)) / Scalar(2) + lo;
      }
    }
    return finite_or_zero(x, C * A) ? Status::ok : Status::non_finite_output;
  }

 private:
  struct Limits {
    std::vector<Scalar> min, max;
    std::ptrdiff_t rows = 1;
  };

  // Accepts [rows, width], [1, width] or [width] (numpy broadcasting against [.., rows, width]).
  static Result<Limits> load_limits(WeightStore& ws, const std::string& key, std::ptrdiff_t rows,
                                    std::ptrdiff_t width) {
    Limits l;
    const auto u = [](std::ptrdiff_t v) { return static_cast<std::uint64_t>(v); };
    for (const bool is_min : {true, false}) {
      const std::string name = "normalizer." + key + (is_min ? ".min" : ".max");
      const io::TensorInfo* t = ws.file().find(name);
      std::vector<std::uint64_t> shape = {u(rows), u(width)};
      if (t != nullptr) {
        if (t->shape == std::vector<std::uint64_t>{1, u(width)}) shape = {1, u(width)};
        if (t->shape == std::vector<std::uint64_t>{u(width)}) shape = {u(width)};
      }
      auto v = ws.load_vector<Scalar>(name, shape);
      if (!v) return v.error();
      for (std::size_t i = 0; i < v.value().size(); ++i)
        if (!std::isfinite(v.value()[i]))
          return make_error(ErrorCode::invalid_config, "tensor '" + name + "': limit [" + std::to_string(i) +
                                                           "] = " + exact_text(v.value()[i]) + " is not finite");
      l.rows = shape.size() == 2 ? static_cast<std::ptrdiff_t>(shape[0]) : 1;
      (is_min ? l.min : l.max) = std::move(v).value();
    }
    // Each may broadcast on its own ([chunk, A] or [1, A]); the maps index both with one offset.
    if (l.min.size() != l.max.size())
      return make_error(ErrorCode::shape_mismatch, "tensors 'normalizer." + key + ".min' and '.max' hold " +
                                                       std::to_string(l.min.size()) + " and " +
                                                       std::to_string(l.max.size()) + " values (they must match)");
    for (std::size_t i = 0; i < l.min.size(); ++i) {
      const Scalar lo = l.min[i], hi = l.max[i], span = hi - lo;
      const auto refuse = [&](const char* why) {
        return make_error(ErrorCode::invalid_config, "tensors 'normalizer." + key + ".min/max' [" +
                                                         std::to_string(i) + "]: min = " + exact_text(lo) +
                                                         ", max = " + exact_text(hi) + ": " + why);
      };
      if (lo > hi) return refuse("min exceeds max");
      if (!std::isfinite(span)) return refuse("the span max - min overflows");
      if (span != Scalar(0) && span < std::numeric_limits<Scalar>::min())
        return refuse("the span max - min is subnormal, so normalising divides by it to inf (equal limits mark a constant)");
    }
    return l;
  }

  NormalizerMode mode_ = NormalizerMode::identity;
  std::ptrdiff_t chunk_ = 0, action_dim_ = 0;
  Limits actions_;
  std::vector<Limits> lowdim_;
};

}  // namespace adapt3r::model
