// SPDX-License-Identifier: MIT
// Colour decoding: u8 RGB to [0, 1] floats, with the reference's CPU or GPU division.
#pragma once

#include <cstddef>
#include <cstdint>

#include "adapt3r/camera/division.hpp"
#include "adapt3r/core/span.hpp"
#include "adapt3r/core/status.hpp"

namespace adapt3r {

/// Writes out[i] = rgb[i] / 255 (the reference's `image / 255.0`), evaluated under `division`.
/// Any layout: element i in, element i out.
/// @return ok, or invalid_argument if the sizes differ (nothing written).
template <class Scalar>
[[nodiscard]] Status decode_rgb(Span<const std::uint8_t> rgb, Span<Scalar> out,
                                DivisionMode division = DivisionMode::true_division) noexcept {
  if (out.size() != rgb.size()) return Status::invalid_argument;
  const Scalar divisor = Scalar(255);
  const Scalar reciprocal = Scalar(1) / divisor;
  for (std::size_t i = 0; i < rgb.size(); ++i)
    out[i] = detail::divide(static_cast<Scalar>(rgb[i]), divisor, reciprocal, division);
  return Status::ok;
}

}  // namespace adapt3r
