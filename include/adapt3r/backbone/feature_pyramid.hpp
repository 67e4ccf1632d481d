// SPDX-License-Identifier: MIT
// FeaturePyramid: torchvision's FeaturePyramidNetwork with one level and no extra blocks.
//
// out = layer(inner(x)): inner is a 1×1 convolution in → hidden with bias, layer a 3×3 pad-1
// convolution hidden → hidden with bias; no norm, no activation (encoder.md §3.3). Weights under
// torchvision ≥ 0.13 names: `<prefix>inner_blocks.0.0.{weight,bias}`,
// `<prefix>layer_blocks.0.0.{weight,bias}`; the older `inner_blocks.0.weight` form is accepted
// too (torchvision remaps it the same way at load).
//
// Thread-safety: immutable after load(); forward() may run concurrently with distinct workspaces.
#pragma once

#include <string>
#include <vector>

#include "adapt3r/compute/thread_pool.hpp"
#include "adapt3r/compute/workspace.hpp"
#include "adapt3r/core/index.hpp"
#include "adapt3r/core/result.hpp"
#include "adapt3r/model/torch_modules.hpp"
#include "adapt3r/model/weight_store.hpp"
#include "adapt3r/nn/conv.hpp"
#include "adapt3r/nn/feature_layout.hpp"

namespace adapt3r::backbone {

template <class Scalar>
class FeaturePyramid {
 public:
  /// Reads the two convolutions under `prefix` (e.g. "encoder.feature_pyramid.").
  [[nodiscard]] static Result<FeaturePyramid> load(model::WeightStore& ws,
                                                   const std::string& prefix,
                                                   std::ptrdiff_t in_channels,
                                                   std::ptrdiff_t hidden) {
    FeaturePyramid f;
    f.in_ = in_channels;
    f.hidden_ = hidden;
    ADAPT3R_TRY(auto inner, load_conv(ws, prefix + "inner_blocks.0", in_channels, hidden, 1));
    ADAPT3R_TRY(auto layer, load_conv(ws, prefix + "layer_blocks.0", hidden, hidden, 3));
    f.inner_ = std::move(inner);
    f.layer_ = std::move(layer);
    return f;
  }

  [[nodiscard]] std::ptrdiff_t in_channels() const noexcept { return in_; }
  [[nodiscard]] std::ptrdiff_t out_channels() const noexcept { return hidden_; }
  /// Returns whether forward() reads an h×w input stored as panels (in_channels ≤ GEMM's KC).
  [[nodiscard]] bool accepts_panels(std::ptrdiff_t h, std::ptrdiff_t w) const noexcept {
    return inner_.accepts_panels(h, w);
  }

  /// Returns the workspace forward() needs for h×w inputs on `threads` participants.
  [[nodiscard]] WorkspaceSize workspace_size(std::ptrdiff_t h, std::ptrdiff_t w,
                                             int threads) const noexcept {
    WorkspaceSize s;
    s.add<Scalar>(
        std::max(inner_.scratch_count(h, w, threads), layer_.scratch_count(h, w, threads)));
    s.add<Scalar>(to_size(nn::layout_size(nn::FeatureLayout::padded, hidden_, h, w)));
    return s;
  }

  /// out[hidden, h, w] = layer(inner(x[in, h, w])), x stored as `layout` (out as planes).
  /// @pre workspace holds workspace_size(h, w, threads); panels only where
  /// accepts_panels(h, w). No allocation, no exception.
  void forward(const Scalar* x, std::ptrdiff_t h, std::ptrdiff_t w, Scalar* out,
               Span<std::byte> workspace, ThreadPool* pool = nullptr,
               nn::FeatureLayout layout = nn::FeatureLayout::planes) const noexcept {
    ADAPT3R_ASSERT(workspace.size() >= workspace_size(h, w, pool ? pool->threads() : 1).bytes(),
                   "FeaturePyramid::forward: workspace smaller than workspace_size()");
    Arena arena(workspace);
    const int threads = pool ? pool->threads() : 1;
    Span<Scalar> scratch = arena.allocate<Scalar>(
        std::max(inner_.scratch_count(h, w, threads), layer_.scratch_count(h, w, threads)));
    const nn::FeatureLayout m = mid_layout(h, w, threads);
    Scalar* mid =
        arena.allocate<Scalar>(to_size(nn::layout_size(nn::FeatureLayout::padded, hidden_, h, w)))
            .data();
    inner_.forward(x, 1, h, w, mid, scratch, pool, nn::Activation::none, false, layout, m);
    layer_.forward(mid, 1, h, w, out, scratch, pool, nn::Activation::none, false, m);
  }

  /// Multiply-accumulates of one forward pass at h×w.
  [[nodiscard]] double macs(std::ptrdiff_t h, std::ptrdiff_t w) const noexcept {
    return static_cast<double>(h * w) * static_cast<double>(in_ * hidden_ + hidden_ * hidden_ * 9);
  }

 private:
  static Result<nn::Conv2d<Scalar>> load_conv(model::WeightStore& ws, const std::string& base,
                                              std::ptrdiff_t in, std::ptrdiff_t out,
                                              std::ptrdiff_t k) {
    const std::string name =
        ws.contains(base + ".0.weight") ? base + ".0" : base;  // torchvision v2 or v1 keys
    nn::Conv2dOptions o;
    o.in_channels = in;
    o.out_channels = out;
    o.kernel_h = o.kernel_w = k;
    o.pad_h = o.pad_w = k / 2;
    return model::load_conv2d<Scalar>(ws, name + ".", o);
  }

  // inner → layer padded where the rows are whole GEMM panels, on one thread (as layer1's, see
  // resnet_layer1.hpp): the 3×3 then copies nothing.
  [[nodiscard]] nn::FeatureLayout mid_layout(std::ptrdiff_t h, std::ptrdiff_t w,
                                             int threads) const noexcept {
    return threads == 1 ? nn::handover_layout(inner_, h, w, layer_) : nn::FeatureLayout::planes;
  }

  nn::Conv2d<Scalar> inner_, layer_;
  std::ptrdiff_t in_ = 0, hidden_ = 0;
};

}  // namespace adapt3r::backbone
