// SPDX-License-Identifier: MIT
// Depth decoding: raw u16 (with a scale) or float images to metres plus a validity mask.
#pragma once

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>

#include "adapt3r/camera/division.hpp"
#include "adapt3r/core/span.hpp"
#include "adapt3r/core/status.hpp"

namespace adapt3r {

/// What a depth reading of 0, a negative one or one beyond range means.
enum class DepthPolicy : std::uint8_t {
  /// Every finite reading is kept as is: 0 deprojects to the camera centre, exactly as the
  /// authors' code does, and only the crops remove it. The default (their checkpoints saw this).
  reference,
  /// Readings <= 0 or > max_range_m are flagged invalid (their points are then masked).
  flag_invalid,
};

/// Depth conversion settings. NaN and +-inf readings are flagged invalid under every policy.
template <class Scalar>
struct DepthDecoding {
  /// Raw u16 units per metre: 1000 for millimetres (the reference: MuJoCo depth stored in mm).
  Scalar u16_units_per_metre = Scalar(1000);
  /// Raw float units per metre: 1 for metres; 1000 for float images holding mm (the reference's
  /// inference path, whose frame stacker turns the u16 mm image into float32).
  Scalar float_units_per_metre = Scalar(1);
  DepthPolicy policy = DepthPolicy::reference;
  /// Used by flag_invalid only: readings beyond it are invalid.
  Scalar max_range_m = std::numeric_limits<Scalar>::infinity();
  /// The reference's CPU conversion is a float division; DivisionMode::reciprocal_product is CUDA's.
  DivisionMode division = DivisionMode::true_division;
};

namespace detail {
template <class Scalar, class Raw>
[[nodiscard]] Status decode_depth_impl(Span<const Raw> raw, Span<Scalar> depth_m,
                                       Span<std::uint8_t> valid, Scalar units_per_metre,
                                       const DepthDecoding<Scalar>& opt) noexcept {
  if (depth_m.size() != raw.size() || (!valid.empty() && valid.size() != raw.size()))
    return Status::invalid_argument;
  if (!(units_per_metre > Scalar(0)) || !std::isfinite(units_per_metre))
    return Status::invalid_argument;
  const Scalar reciprocal = Scalar(1) / units_per_metre;
  const bool flag = opt.policy == DepthPolicy::flag_invalid;
  std::size_t n_valid = 0;
  for (std::size_t i = 0; i < raw.size(); ++i) {
    const Scalar d = divide(static_cast<Scalar>(raw[i]), units_per_metre, reciprocal, opt.division);
    bool ok = std::isfinite(d);
    if (flag) ok = ok && d > Scalar(0) && d <= opt.max_range_m;
    // Invalid readings become 0 m so nothing downstream can turn them into NaN.
    depth_m[i] = ok ? d : Scalar(0);
    if (!valid.empty()) valid[i] = ok ? 1 : 0;
    n_valid += ok ? 1u : 0u;
  }
  return n_valid == 0 && !raw.empty() ? Status::no_valid_depth : Status::ok;
}
}  // namespace detail

/// Converts a raw u16 depth image to metres: depth_m[i] = raw[i] / u16_units_per_metre, and
/// valid[i] = 1 if the reading is kept under `options.policy`, else 0 (and depth_m[i] = 0).
/// `valid` may be empty. Any layout: element i in, element i out.
/// @return ok; no_valid_depth if no reading is valid (outputs still written); invalid_argument
///         if the sizes differ or the scale is not finite and positive (nothing written).
template <class Scalar>
[[nodiscard]] Status decode_depth(Span<const std::uint16_t> raw, Span<Scalar> depth_m,
                                  Span<std::uint8_t> valid,
                                  const DepthDecoding<Scalar>& options = {}) noexcept {
  return detail::decode_depth_impl(raw, depth_m, valid, options.u16_units_per_metre, options);
}

/// Converts a float depth image (metres, or other units via float_units_per_metre) as the u16
/// overload does. NaN and +-inf readings are invalid under every policy.
template <class Scalar>
[[nodiscard]] Status decode_depth(Span<const float> raw, Span<Scalar> depth_m,
                                  Span<std::uint8_t> valid,
                                  const DepthDecoding<Scalar>& options = {}) noexcept {
  return detail::decode_depth_impl(raw, depth_m, valid, options.float_units_per_metre, options);
}

}  // namespace adapt3r
