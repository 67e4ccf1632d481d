// SPDX-License-Identifier: MIT
// Backbone input normalisation: u8 RGB [H, W, 3] (row 0 = top) → [3, H, W] = (rgb/255 − mean) / std,
// with CLIP's constants (the CLIP backbones) or ImageNet's (the torchvision ResNets).
#pragma once

#include <cstddef>
#include <cstdint>

#include "adapt3r/camera/division.hpp"
#include "adapt3r/config.hpp"
#include "adapt3r/core/index.hpp"
#include "adapt3r/core/span.hpp"
#include "adapt3r/core/status.hpp"

namespace adapt3r::backbone {

/// Per-channel (R, G, B) mean and standard deviation of a backbone's input normalisation, rounded
/// to Scalar when used (float: the reference's float32 Normalize tensors).
struct InputNormalization {
  double mean[3];
  double std_dev[3];
};

/// CLIP's preprocessing constants (openai/CLIP `_transform`): the CLIP RN50 / RN101 backbones.
inline constexpr InputNormalization kClipNormalization = {{0.48145466, 0.4578275, 0.40821073},
                                                          {0.26862954, 0.26130258, 0.27577711}};
/// ImageNet's (the authors' resnet.py, configs.md §4.1): the torchvision-layout ResNets.
inline constexpr InputNormalization kImageNetNormalization = {{0.485, 0.456, 0.406},
                                                              {0.229, 0.224, 0.225}};

/// Writes out[c, y, x] = (rgb[y, x, c] / 255 − mean[c]) / std[c], evaluated in Scalar in exactly
/// the reference's order (`image / 255.0`, then torchvision Normalize's subtract and divide), so
/// float results equal PyTorch's bit for bit. No resize or crop: the reference feeds the image as
/// is (no 224 resize). `division` selects CPU or GPU `/255`.
/// @return ok, or invalid_argument if a size does not match H·W·3 (nothing written).
template <class Scalar>
[[nodiscard]] Status normalize_input(Span<const std::uint8_t> rgb_hwc, std::ptrdiff_t H,
                                     std::ptrdiff_t W, Span<Scalar> out_chw,
                                     const InputNormalization& norm,
                                     DivisionMode division = DivisionMode::true_division) noexcept {
  ADAPT3R_FP_CONTRACT_OFF_SCOPE
  const auto n = to_size(H * W);
  if (H <= 0 || W <= 0 || rgb_hwc.size() != 3 * n || out_chw.size() != 3 * n)
    return Status::invalid_argument;
  const Scalar divisor = Scalar(255), reciprocal = Scalar(1) / divisor;
  for (int c = 0; c < 3; ++c) {
    const auto mean = static_cast<Scalar>(norm.mean[c]);
    const auto std_dev = static_cast<Scalar>(norm.std_dev[c]);
    Scalar* ADAPT3R_RESTRICT dst = out_chw.data() + to_size(c) * n;
    const std::uint8_t* ADAPT3R_RESTRICT src = rgb_hwc.data() + c;
    // The mode is hoisted out of the loops so each one vectorises.
    if (division == DivisionMode::true_division) {
      for (std::size_t i = 0; i < n; ++i)
        dst[i] = (static_cast<Scalar>(src[3 * i]) / divisor - mean) / std_dev;
    } else {
      for (std::size_t i = 0; i < n; ++i)
        dst[i] = (static_cast<Scalar>(src[3 * i]) * reciprocal - mean) / std_dev;
    }
  }
  return Status::ok;
}

/// normalize_input with CLIP's constants.
template <class Scalar>
[[nodiscard]] Status clip_normalize(Span<const std::uint8_t> rgb_hwc, std::ptrdiff_t H,
                                    std::ptrdiff_t W, Span<Scalar> out_chw,
                                    DivisionMode division = DivisionMode::true_division) noexcept {
  return normalize_input<Scalar>(rgb_hwc, H, W, out_chw, kClipNormalization, division);
}

}  // namespace adapt3r::backbone
