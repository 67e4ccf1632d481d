// SPDX-License-Identifier: MIT
// The paper's attention pictures: a camera image with the FPS-selected points drawn over it,
// coloured by the pooling's attention (viridis, brightest = most attended), and the pixels whose
// points the crops (or invalid depth) removed dimmed. Off the control loop: drawing allocates.
//
//   auto v = viz::stage_views(policy.encoder().config(), obs, ws.encoder());  // record_attention on
//   std::vector<std::uint8_t> img(obs.height * obs.width * 3);
//   viz::draw_attention(v, /*camera=*/0, Span<std::uint8_t>(img.data(), img.size()));
#pragma once

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <numeric>
#include <vector>

#include "adapt3r/core/finite.hpp"
#include "adapt3r/core/span.hpp"
#include "adapt3r/core/status.hpp"
#include "adapt3r/encoder/encoder_config.hpp"
#include "adapt3r/encoder/encoder_workspace.hpp"
#include "adapt3r/geometry/resize.hpp"
#include "adapt3r/observation/observation.hpp"
#include "adapt3r/viz/colormap.hpp"

namespace adapt3r::viz {

/// What the pictures are drawn from: the observation's images and one encode()'s stages.
/// The cloud is the organised grid of the features, camera-major: point i is camera
/// i / (gh·gw), grid row (i mod gh·gw) / gw, column i mod gw, and reads the image pixel the
/// encoder's nearest resize picks for it (NearestRule::floor, the reference's).
template <class Scalar>
struct StageViews {
  std::size_t n_cam = 0, height = 0, width = 0;  ///< the images
  std::size_t grid_height = 0, grid_width = 0;   ///< the cloud's grid per camera (H/4, W/4)
  Span<const std::uint8_t> rgb;                  ///< [n_cam, H, W, 3]
  Span<const std::uint8_t> mask;                 ///< [n_cam·gh·gw], 1 = kept by the crops
  Span<const Scalar> points_hand;                ///< [n_cam·gh·gw, 3], hand frame
  Span<const std::int64_t> fps_indices;          ///< [P]
  Span<const Scalar> attention;                  ///< [heads, P] (record_attention)

  [[nodiscard]] std::size_t cloud_points() const noexcept {
    return n_cam * grid_height * grid_width;
  }
  /// invalid_argument unless every view has the size the others imply, every index is in range
  /// and the attention is finite (it is sorted: a NaN would break the ordering).
  [[nodiscard]] Status validate() const noexcept {
    const std::size_t N = cloud_points(), P = fps_indices.size();
    if (N == 0 || grid_height > height || grid_width > width ||
        rgb.size() != n_cam * height * width * 3 || mask.size() != N ||
        points_hand.size() != 3 * N || P == 0 || attention.size() % P != 0 || attention.empty() ||
        !all_finite(attention))
      return Status::invalid_argument;
    for (const std::int64_t i : fps_indices)
      if (i < 0 || static_cast<std::size_t>(i) >= N) return Status::invalid_argument;
    return Status::ok;
  }
  /// The image pixel (row, column) point i reads.
  [[nodiscard]] std::pair<std::size_t, std::size_t> source_pixel(std::size_t i) const noexcept {
    const std::size_t cell = i % (grid_height * grid_width);
    return {nearest_source_index(cell / grid_width, height, grid_height),
            nearest_source_index(cell % grid_width, width, grid_width)};
  }
  /// Attention of the selected point k, averaged over the heads.
  [[nodiscard]] Scalar mean_attention(std::size_t k) const noexcept {
    const std::size_t P = fps_indices.size(), heads = attention.size() / P;
    Scalar s = 0;
    for (std::size_t h = 0; h < heads; ++h) s += attention[h * P + k];
    return s / static_cast<Scalar>(heads);
  }
};

/// The views of the last encode() on `w` for `obs` under the model `c`.
template <class Scalar>
[[nodiscard]] StageViews<Scalar> stage_views(const encoder::EncoderConfig& c,
                                             const Observation& obs,
                                             const encoder::EncoderWorkspace<Scalar>& w) noexcept {
  StageViews<Scalar> v;
  v.n_cam = obs.n_cam;
  v.height = obs.height;
  v.width = obs.width;
  v.grid_height = to_size(c.feature_height());
  v.grid_width = to_size(c.feature_width());
  v.rgb = obs.rgb;
  v.mask = w.mask();
  v.points_hand = w.points_hand();
  v.fps_indices = w.fps_indices();
  v.attention = w.attention();
  return v;
}

struct OverlayOptions {
  int dot_radius_px = 1;     ///< disc radius of a selected point, image pixels
  float dim_factor = 0.35f;  ///< brightness kept where the crops removed the point
};

/// Draws camera `camera`'s picture into `out` [H, W, 3] (u8 RGB). The colour is the attention's
/// rank among the selected points of all cameras (least attended dark purple, most attended
/// yellow; one scale for all cameras, so the pictures of one frame compare): the weights are
/// heavy-tailed and mostly near 1/P, so a linear scale shows one colour. The most attended points
/// are drawn last (on top).
/// @return invalid_argument for inconsistent views, a camera out of range or a wrong `out` size.
template <class Scalar>
[[nodiscard]] Status draw_attention(const StageViews<Scalar>& v, std::size_t camera,
                                    Span<std::uint8_t> out, const OverlayOptions& o = {}) {
  if (v.validate() != Status::ok || camera >= v.n_cam || out.size() != v.height * v.width * 3 ||
      o.dot_radius_px < 0)
    return Status::invalid_argument;
  const std::size_t H = v.height, W = v.width, gh = v.grid_height, gw = v.grid_width;
  const std::uint8_t* img = v.rgb.data() + camera * H * W * 3;
  const std::uint8_t* mask = v.mask.data() + camera * gh * gw;
  for (std::size_t y = 0; y < H; ++y)
    for (std::size_t x = 0; x < W; ++x) {
      const bool kept = mask[(y * gh / H) * gw + x * gw / W] != 0;
      for (std::size_t c = 0; c < 3; ++c) {
        const std::size_t i = (y * W + x) * 3 + c;
        out[i] =
            kept ? img[i] : static_cast<std::uint8_t>(static_cast<float>(img[i]) * o.dim_factor);
      }
    }
  const std::size_t P = v.fps_indices.size();
  std::vector<Scalar> att(P);
  for (std::size_t k = 0; k < P; ++k) att[k] = v.mean_attention(k);
  std::vector<std::size_t> order(P);
  std::iota(order.begin(), order.end(), std::size_t{0});
  std::stable_sort(order.begin(), order.end(),
                   [&](std::size_t a, std::size_t b) { return att[a] < att[b]; });
  const long r = o.dot_radius_px;
  for (std::size_t rank = 0; rank < P; ++rank) {
    const std::size_t k = order[rank];
    const auto i = static_cast<std::size_t>(v.fps_indices[k]);
    if (i / (gh * gw) != camera) continue;
    const auto [py, px] = v.source_pixel(i);
    const Rgb8 colour =
        viridis(P > 1 ? static_cast<float>(rank) / static_cast<float>(P - 1) : 1.0f);
    for (long dy = -r; dy <= r; ++dy)
      for (long dx = -r; dx <= r; ++dx) {
        const long y = static_cast<long>(py) + dy, x = static_cast<long>(px) + dx;
        if (dx * dx + dy * dy > r * r || y < 0 || x < 0 || y >= static_cast<long>(H) ||
            x >= static_cast<long>(W))
          continue;
        std::uint8_t* p =
            out.data() + (static_cast<std::size_t>(y) * W + static_cast<std::size_t>(x)) * 3;
        p[0] = colour.r;
        p[1] = colour.g;
        p[2] = colour.b;
      }
  }
  return Status::ok;
}

}  // namespace adapt3r::viz
