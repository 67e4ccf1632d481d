// SPDX-License-Identifier: MIT
// The authors' limits normalisation: the `normalizer` settings of adapt3r.config and validated
// min/max statistics (`normalizer.<key>.{min,max}`, docs/model_format.md §2.3, §3.4) with both
// maps. The encoder normalises proprioception with them (encoder/proprio_normalizer.hpp), the
// policy un-normalises actions (policy/action_normalizer.hpp).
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
#include "adapt3r/core/index.hpp"
#include "adapt3r/core/result.hpp"
#include "adapt3r/core/span.hpp"
#include "adapt3r/core/status.hpp"
#include "adapt3r/model/config_reader.hpp"
#include "adapt3r/model/weight_store.hpp"

namespace adapt3r::model {

/// `normalizer.mode`.
enum class NormalizerMode { identity, limits };

/// The `normalizer` object at the root of adapt3r.config: the mode and the keys it normalises.
struct NormalizerSettings {
  NormalizerMode mode = NormalizerMode::identity;
  std::vector<std::string> keys;

  /// Whether limits mode normalises `key` (identity mode normalises nothing).
  [[nodiscard]] bool normalizes(const std::string& key) const {
    return mode == NormalizerMode::limits && std::find(keys.begin(), keys.end(), key) != keys.end();
  }

  /// Reads and validates `normalizer`: mode identity or limits; in limits mode the keys, and
  /// output_min/output_max (if present) equal to -1 and 1, the only range the runtime implements.
  [[nodiscard]] static Result<NormalizerSettings> read(const ConfigReader& root) {
    ADAPT3R_TRY(auto cfg, root.object("normalizer"));
    ADAPT3R_TRY(auto mode, cfg.choice("mode", {"identity", "limits"}));
    NormalizerSettings n;
    if (mode == "identity") return n;
    n.mode = NormalizerMode::limits;
    for (const auto& [bound, expected] :
         {std::pair<const char*, double>{"output_min", -1.0}, {"output_max", 1.0}}) {
      if (!cfg.has(bound)) continue;
      ADAPT3R_TRY(auto v, cfg.number(bound));
      if (v != expected)
        return cfg.invalid(bound, "must be " + std::to_string(static_cast<int>(expected)) +
                                      " (the only limits range the runtime implements)");
    }
    ADAPT3R_TRY(n.keys, cfg.strings("keys"));
    if (!n.normalizes("actions"))
      return cfg.invalid("keys", "limits mode needs \"actions\" among the keys");
    return n;
  }
};

/// One key's limits, [rows, width] (one row per chunk position for actions, one row for a lowdim
/// key), and the authors' maps at inference (encoder.md §13, heads.md §1.2), range [-1, 1]:
///
///     normalise:    y = ((x - min) * 2) / (max - min) + (-1),   y = 0 where max == min
///     unnormalise:  x = ((y - (-1)) * (max - min)) / 2 + min    (no equal-limits guard)
///
/// each evaluated in Scalar in exactly this order and never contracted into FMAs, so float
/// results equal PyTorch's (normalise, torch float32) and numpy's (unnormalise, float32) bit for
/// bit. Statistics broadcast numpy-style: [rows, width], or [1, width] / [width] shared by every
/// row.
///
/// Limits that load make both maps finite and meaningful: every `min <= max`, every span
/// `max - min` finite in Scalar, and every non-zero span normal (a subnormal span divides a unit
/// difference to inf). A file that breaks any of these is refused at load, naming the tensors,
/// the index and the values; statistics of real data (a min and a max over samples) always meet
/// them. A finite input far outside the limits can still overflow: both maps then return
/// `non_finite_output` with zeros, never inf.
///
/// Thread-safety: immutable after load(); the maps are const and allocation-free.
template <class Scalar>
class Limits {
 public:
  Limits() = default;

  /// Loads `normalizer.<key>.min` and `.max`, each [rows, width], [1, width] or [width].
  [[nodiscard]] static Result<Limits> load(WeightStore& ws, const std::string& key,
                                           std::ptrdiff_t rows, std::ptrdiff_t width) {
    Limits l;
    l.width_ = to_size(width);
    const auto u = [](std::ptrdiff_t v) { return static_cast<std::uint64_t>(v); };
    for (const bool is_min : {true, false}) {
      const std::string name = "normalizer." + key + (is_min ? ".min" : ".max");
      const io::TensorInfo* t = ws.file().find(name);
      std::vector<std::uint64_t> shape = {u(rows), u(width)};
      if (t != nullptr) {
        if (t->shape == std::vector<std::uint64_t>{1, u(width)}) shape = {1, u(width)};
        if (t->shape == std::vector<std::uint64_t>{u(width)}) shape = {u(width)};
      }
      ADAPT3R_TRY(auto v, ws.load_vector<Scalar>(name, shape));
      for (std::size_t i = 0; i < v.size(); ++i)
        if (!std::isfinite(v[i]))
          return make_error(ErrorCode::invalid_config,
                            "tensor '" + name + "': limit [" + std::to_string(i) +
                                "] = " + exact_text(v[i]) + " is not finite");
      l.rows_ = shape.size() == 2 ? to_size(shape[0]) : 1;
      (is_min ? l.min_ : l.max_) = std::move(v);
    }
    // Each may broadcast on its own ([chunk, A] or [1, A]); the maps index both with one offset.
    if (l.min_.size() != l.max_.size())
      return make_error(ErrorCode::shape_mismatch,
                        "tensors 'normalizer." + key + ".min' and '.max' hold " +
                            std::to_string(l.min_.size()) + " and " +
                            std::to_string(l.max_.size()) + " values (they must match)");
    for (std::size_t i = 0; i < l.min_.size(); ++i) {
      const Scalar lo = l.min_[i], hi = l.max_[i], span = hi - lo;
      const auto refuse = [&](const char* why) {
        return make_error(ErrorCode::invalid_config, "tensors 'normalizer." + key + ".min/max' [" +
                                                         std::to_string(i) +
                                                         "]: min = " + exact_text(lo) +
                                                         ", max = " + exact_text(hi) + ": " + why);
      };
      if (lo > hi) return refuse("min exceeds max");
      if (!std::isfinite(span)) return refuse("the span max - min overflows");
      if (span != Scalar(0) && span < std::numeric_limits<Scalar>::min())
        return refuse(
            "the span max - min is subnormal, so normalising divides by it to inf (equal limits "
            "mark a constant)");
    }
    return l;
  }

  /// No statistics (a key the normalizer leaves alone, or identity mode): both maps copy `width`
  /// values per row.
  [[nodiscard]] static Limits identity(std::ptrdiff_t width) noexcept {
    Limits l;
    l.width_ = to_size(width);
    return l;
  }

  /// True when there are no statistics (identity()): both maps copy.
  [[nodiscard]] bool empty() const noexcept { return min_.empty(); }
  /// Values per row.
  [[nodiscard]] std::size_t width() const noexcept { return width_; }

  /// out[d] = normalise(raw[d]) with the first row's limits (a copy when empty()).
  /// out may alias raw.
  /// @return ok; invalid_argument (raw's length is not the width; out untouched);
  ///   non_finite_input (a raw value is NaN/inf) or non_finite_output (a finite value so far
  ///   outside the limits that it overflows), both with every out[d] = 0.
  [[nodiscard]] ADAPT3R_NO_FP_CONTRACT Status normalize(Span<const Scalar> raw,
                                                        Scalar* out) const noexcept {
    ADAPT3R_FP_CONTRACT_OFF_SCOPE
    if (!empty() && raw.size() != width_) return Status::invalid_argument;
    if (!all_finite(raw)) {
      std::fill_n(out, raw.size(), Scalar(0));
      return Status::non_finite_input;
    }
    for (std::size_t i = 0; i < raw.size(); ++i) {
      const Scalar x = raw[i];
      if (empty()) {
        out[i] = x;
        continue;
      }
      const Scalar lo = min_[i], hi = max_[i];
      out[i] = hi == lo ? Scalar(0) : ((x - lo) * Scalar(2)) / (hi - lo) + Scalar(-1);
    }
    return finite_or_zero(out, raw.size()) ? Status::ok : Status::non_finite_output;
  }

  /// x [rows, width] = unnormalise(y), row r with row r's limits (or the shared row). x may alias
  /// y; a copy when empty().
  /// @return ok; non_finite_input (a y value is NaN/inf) or non_finite_output (a finite y so
  ///   large that the affine map overflows), both with every x = 0.
  [[nodiscard]] ADAPT3R_NO_FP_CONTRACT Status unnormalize(const Scalar* y, Scalar* x,
                                                          std::size_t rows) const noexcept {
    ADAPT3R_FP_CONTRACT_OFF_SCOPE
    const std::size_t A = width_, n = rows * A;
    if (!all_finite(y, n)) {
      std::fill_n(x, n, Scalar(0));
      return Status::non_finite_input;
    }
    for (std::size_t r = 0; r < rows; ++r) {
      for (std::size_t a = 0; a < A; ++a) {
        const std::size_t i = r * A + a;
        if (empty()) {
          x[i] = y[i];
          continue;
        }
        const std::size_t s = (rows_ == 1 ? 0 : r) * A + a;
        const Scalar lo = min_[s], hi = max_[s];
        x[i] = ((y[i] - Scalar(-1)) * (hi - lo)) / Scalar(2) + lo;
      }
    }
    return finite_or_zero(x, n) ? Status::ok : Status::non_finite_output;
  }

 private:
  std::vector<Scalar> min_, max_;
  std::size_t rows_ = 1, width_ = 0;
};

}  // namespace adapt3r::model
