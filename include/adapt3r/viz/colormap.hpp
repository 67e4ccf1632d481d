// SPDX-License-Identifier: MIT
// A perceptual colour map for the attention pictures: viridis (van der Walt and Smith, CC0),
// matplotlib's 256-entry table sampled at 17 evenly spaced points and interpolated linearly
// between them (within 0.01 of the full table per channel).
#pragma once

#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>

namespace adapt3r::viz {

/// An 8-bit sRGB colour.
struct Rgb8 {
  std::uint8_t r = 0, g = 0, b = 0;
};

/// viridis(t) for t in [0, 1] (dark purple → yellow); t is clamped, NaN maps to 0.
[[nodiscard]] inline Rgb8 viridis(float t) noexcept {
  static constexpr std::array<std::array<float, 3>, 17> kStops = {{
      {0.2670f, 0.0049f, 0.3294f},
      {0.2823f, 0.0950f, 0.4173f},
      {0.2788f, 0.1755f, 0.4834f},
      {0.2590f, 0.2515f, 0.5247f},
      {0.2297f, 0.3224f, 0.5457f},
      {0.1994f, 0.3876f, 0.5546f},
      {0.1727f, 0.4488f, 0.5579f},
      {0.1490f, 0.5081f, 0.5573f},
      {0.1276f, 0.5669f, 0.5506f},
      {0.1206f, 0.6258f, 0.5335f},
      {0.1579f, 0.6838f, 0.5017f},
      {0.2461f, 0.7389f, 0.4520f},
      {0.3692f, 0.7889f, 0.3829f},
      {0.5160f, 0.8312f, 0.2943f},
      {0.6785f, 0.8637f, 0.1895f},
      {0.8456f, 0.8873f, 0.0997f},
      {0.9932f, 0.9062f, 0.1439f},
  }};
  if (!(t > 0.0f)) t = 0.0f;  // also NaN
  if (t > 1.0f) t = 1.0f;
  const float x = t * static_cast<float>(kStops.size() - 1);
  const auto i = static_cast<std::size_t>(
      x >= static_cast<float>(kStops.size() - 1) ? kStops.size() - 2 : static_cast<std::size_t>(x));
  const float f = x - static_cast<float>(i);
  const auto channel = [&](std::size_t c) {
    const float v = kStops[i][c] + f * (kStops[i + 1][c] - kStops[i][c]);
    return static_cast<std::uint8_t>(std::lround(v * 255.0f));
  };
  return {channel(0), channel(1), channel(2)};
}

}  // namespace adapt3r::viz
