// SPDX-License-Identifier: MIT
// ResNetLayer1: the stem + layer1 of the 2D backbone Adapt3R runs per camera: CLIP's
// ModifiedResNet (RN50 and RN101 run the same computation) or the authors' torchvision-layout
// "resnet50" / "resnet18" (configs.md §4).
//
// Architecture, input [3, H, W] normalised (input_normalization.hpp), output [256, H/4, W/4]:
//   CLIP stem         conv1 3→32 3×3 stride 2 pad 1, BN, ReLU; conv2 32→32 3×3, BN, ReLU;
//                     conv3 32→64 3×3, BN, ReLU; AvgPool2d(2)            (encoder.md §3.2)
//   torchvision stem  conv1 3→64 7×7 stride 2 pad 3, BN, ReLU; MaxPool2d(3, 2, 1)
//   layer1            bottlenecks (planes 64, expansion 4, stride 1): 1×1 → 3×3 → 1×1 with BN, the
//                     first with a 1×1 + BN downsample on the shortcut;
//                     out = relu(bn3(conv3(.)) + identity). Three blocks, except the authors'
//                     "resnet18", which is a Bottleneck [2, 2, 2, 2] network: two (configs.md §4.1).
//                     At stride 1 CLIP's anti-aliasing AvgPool2d is the identity, so both layouts
//                     compute the same block.
// BatchNorm uses the checkpoint's running statistics (neither CLIP's nor torchvision's defaults:
// encoder.md §3.4, configs.md §4.1) and is folded into the preceding convolution at load; the
// shortcut add and the final ReLU are fused into conv3's GEMM epilogue. Where H/4·W/4 fits
// panels (nn/feature_layout.hpp), each block's conv2 → conv3 activation is stored as panels, and
// so is the output if the caller asks: the 1×1 convolutions that read them need no packing.
// Where the rows are whole GEMM panels, the inputs of the stride-1 3×3 convolutions (CLIP's
// stem.conv2 and conv3; on one thread each block's conv2) are written padded, so those read them
// without a copy. The values do not depend on any of this. Weights are read under the
// authors' names (`<prefix>conv1.weight`, `<prefix>layer1.0.downsample.1.running_var`, ...);
// layers 2–4, CLIP's attention pool and torchvision's fc are marked as ignored.
//
// Thread-safety: immutable after load(); forward() may run concurrently with distinct workspaces.
#pragma once

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "adapt3r/backbone/input_normalization.hpp"
#include "adapt3r/compute/thread_pool.hpp"
#include "adapt3r/compute/workspace.hpp"
#include "adapt3r/core/index.hpp"
#include "adapt3r/core/result.hpp"
#include "adapt3r/model/torch_modules.hpp"
#include "adapt3r/model/weight_store.hpp"
#include "adapt3r/nn/conv.hpp"
#include "adapt3r/nn/feature_layout.hpp"
#include "adapt3r/nn/pooling.hpp"

namespace adapt3r::backbone {

namespace detail {

/// Loads `<name>.weight` [out, in, k, k] (no bias) and the BatchNorm `<bn>.*` that follows it.
template <class Scalar>
[[nodiscard]] Result<nn::Conv2d<Scalar>> load_conv_bn(model::WeightStore& ws,
                                                      const std::string& conv,
                                                      const std::string& bn,
                                                      const nn::Conv2dOptions& o) {
  const auto oc = static_cast<std::uint64_t>(o.out_channels);
  ADAPT3R_TRY(auto w, ws.load_vector<Scalar>(conv + ".weight", model::conv2d_weight_shape(o)));
  std::vector<Scalar> p[4];
  const char* names[4] = {".weight", ".bias", ".running_mean", ".running_var"};
  for (int i = 0; i < 4; ++i) {
    ADAPT3R_TRY(p[i], ws.load_vector<Scalar>(bn + names[i], {oc}));
  }
  (void)ws.tensor(bn + ".num_batches_tracked", {});  // a counter, not used at inference
  auto c = nn::Conv2d<Scalar>::create_with_batchnorm(
      Span<const Scalar>(w), Span<const Scalar>(), Span<const Scalar>(p[0]),
      Span<const Scalar>(p[1]), Span<const Scalar>(p[2]), Span<const Scalar>(p[3]), 1e-5, o);
  if (!c) {
    Error e = c.error();
    e.message = conv + ": " + e.message;
    return e;
  }
  return c;
}

[[nodiscard]] inline nn::Conv2dOptions conv_options(std::ptrdiff_t in, std::ptrdiff_t out,
                                                    std::ptrdiff_t k, std::ptrdiff_t stride = 1) {
  nn::Conv2dOptions o;
  o.in_channels = in;
  o.out_channels = out;
  o.kernel_h = o.kernel_w = k;
  o.stride_h = o.stride_w = stride;
  o.pad_h = o.pad_w = k / 2;
  return o;
}

}  // namespace detail

/// Which backbone builds the stem and layer1 (the authors' `backbone_type`, and for CLIP its
/// `clip_model`, which changes only the weights).
enum class BackboneType : std::uint8_t {
  clip,      ///< CLIP ModifiedResNet (RN50, RN101): 3-conv stem + avg pool, 3 blocks, CLIP norm
  resnet50,  ///< torchvision ResNet, Bottleneck [3, 4, 6, 3]: 7×7 stem + max pool, 3 blocks
  resnet18,  ///< the authors' "resnet18": Bottleneck [2, 2, 2, 2] (not ImageNet's ResNet-18), 2 blocks
};

/// The input normalisation each backbone was built with.
[[nodiscard]] constexpr const InputNormalization& input_normalization(BackboneType t) noexcept {
  return t == BackboneType::clip ? kClipNormalization : kImageNetNormalization;
}

template <class Scalar>
class ResNetLayer1 {
 public:
  static constexpr std::ptrdiff_t out_channels = 256;
  static constexpr std::ptrdiff_t stride = 4;

  /// Reads the stem and layer1 of `type` under `prefix` (e.g. "encoder.backbone.") and folds
  /// BatchNorm. A tensor of another layout (a CLIP stem in a resnet50 file, a third block in a
  /// resnet18 one) is an error naming it.
  [[nodiscard]] static Result<ResNetLayer1> load(model::WeightStore& ws, const std::string& prefix,
                                                 BackboneType type = BackboneType::clip) {
    using detail::conv_options;
    using detail::load_conv_bn;
    ResNetLayer1 m;
    m.type_ = type;
    if (type == BackboneType::clip) {
      const char* stem[3] = {"1", "2", "3"};
      const std::ptrdiff_t stem_io[3][2] = {{3, 32}, {32, 32}, {32, 64}};
      for (int i = 0; i < 3; ++i) {
        ADAPT3R_TRY(m.stem_[i], load_conv_bn<Scalar>(
                                    ws, prefix + "conv" + stem[i], prefix + "bn" + stem[i],
                                    conv_options(stem_io[i][0], stem_io[i][1], 3, i == 0 ? 2 : 1)));
      }
    } else {
      ADAPT3R_TRY(m.stem_[0], load_conv_bn<Scalar>(ws, prefix + "conv1", prefix + "bn1",
                                                   conv_options(3, 64, 7, 2)));
    }
    m.n_blocks_ = type == BackboneType::resnet18 ? 2 : 3;
    for (int b = 0; b < m.n_blocks_; ++b) {
      const std::string p = prefix + "layer1." + std::to_string(b) + ".";
      const std::ptrdiff_t in = b == 0 ? 64 : 256;
      ADAPT3R_TRY(m.blocks_[b].conv1,
                  load_conv_bn<Scalar>(ws, p + "conv1", p + "bn1", conv_options(in, 64, 1)));
      ADAPT3R_TRY(m.blocks_[b].conv2,
                  load_conv_bn<Scalar>(ws, p + "conv2", p + "bn2", conv_options(64, 64, 3)));
      ADAPT3R_TRY(m.blocks_[b].conv3,
                  load_conv_bn<Scalar>(ws, p + "conv3", p + "bn3", conv_options(64, 256, 1)));
      if (b == 0) {
        ADAPT3R_TRY(m.downsample_, load_conv_bn<Scalar>(ws, p + "downsample.0", p + "downsample.1",
                                                        conv_options(64, 256, 1)));
      }
    }
    for (const char* unused : {"layer2.", "layer3.", "layer4.", "attnpool.", "fc."})
      ws.ignore_prefix(prefix + unused);
    return m;
  }

  [[nodiscard]] BackboneType type() const noexcept { return type_; }

  /// Returns the workspace forward() needs for an H×W input on `threads` participants.
  [[nodiscard]] WorkspaceSize workspace_size(std::ptrdiff_t H, std::ptrdiff_t W,
                                             int threads) const noexcept {
    // The buffers that may be padded are sized padded whatever the thread count, so that a
    // workspace for more threads also holds one thread's.
    const Dims d = dims(H, W);
    WorkspaceSize s;
    s.add<Scalar>(scratch_count(H, W, threads));
    const auto n2 = to_size(d.h2 * d.w2), n4 = to_size(d.h4 * d.w4);
    if (type_ == BackboneType::clip) {
      s.add<Scalar>(padded_count(32, d.h2, d.w2));
      s.add<Scalar>(padded_count(32, d.h2, d.w2));
      s.add<Scalar>(64 * n2);
    } else {
      s.add<Scalar>(64 * n2);
    }
    s.add<Scalar>(64 * n4);
    s.add<Scalar>(padded_count(64, d.h4, d.w4));
    s.add<Scalar>(64 * n4);
    return s;
  }

  /// out[256, H/4, W/4] = layer1(stem(x[3, H, W])), stored as `layout` (FeaturePyramid reads
  /// panels without packing them); the values do not depend on it.
  /// @pre H, W multiples of 4, ≥ 8; panels only if nn::panels_fit(H/4·W/4); `workspace` holds
  /// workspace_size(H, W, threads). No allocation, no exception.
  void forward(const Scalar* x, std::ptrdiff_t H, std::ptrdiff_t W, Scalar* out,
               Span<std::byte> workspace, ThreadPool* pool = nullptr,
               nn::FeatureLayout layout = nn::FeatureLayout::planes) const noexcept {
    ADAPT3R_ASSERT(H % 4 == 0 && W % 4 == 0 && H >= 8 && W >= 8,
                   "ResNetLayer1::forward: H and W must be multiples of 4, at least 8");
    ADAPT3R_ASSERT(
        layout == nn::FeatureLayout::planes ||
            (layout == nn::FeatureLayout::panels && nn::panels_fit<Scalar>((H / 4) * (W / 4))),
        "ResNetLayer1::forward: the output is planes, or panels where H/4 x W/4 fits them");
    ADAPT3R_ASSERT(workspace.size() >= workspace_size(H, W, pool ? pool->threads() : 1).bytes(),
                   "ResNetLayer1::forward: workspace smaller than workspace_size()");
    Arena arena(workspace);
    const int threads = pool ? pool->threads() : 1;
    const Dims d = dims(H, W);
    const auto n2 = to_size(d.h2 * d.w2), n4 = to_size(d.h4 * d.w4);
    Span<Scalar> scratch = arena.allocate<Scalar>(scratch_count(H, W, threads));
    const Layouts l = layouts(H, W, threads);
    if (type_ == BackboneType::clip) {
      using nn::Activation;
      using nn::FeatureLayout;
      Scalar* s1 = arena.allocate<Scalar>(padded_count(32, d.h2, d.w2)).data();
      Scalar* s2 = arena.allocate<Scalar>(padded_count(32, d.h2, d.w2)).data();
      Scalar* s3 = arena.allocate<Scalar>(64 * n2).data();
      stem_[0].forward(x, 1, H, W, s1, scratch, pool, Activation::relu, false,
                       FeatureLayout::planes, l.s1);
      stem_[1].forward(s1, 1, d.h2, d.w2, s2, scratch, pool, Activation::relu, false, l.s1, l.s2);
      stem_[2].forward(s2, 1, d.h2, d.w2, s3, scratch, pool, Activation::relu, false, l.s2);
      Scalar* pooled = arena.allocate<Scalar>(64 * n4).data();
      nn::avg_pool2d<Scalar>(s3, 64, d.h2, d.w2, nn::Pool2dOptions{2, 2, 0}, pooled, pool);
      run_layer1(pooled, d, l, out, layout, arena, scratch, pool);
    } else {
      Scalar* s1 = arena.allocate<Scalar>(64 * n2).data();
      stem_[0].forward(x, 1, H, W, s1, scratch, pool, nn::Activation::relu);
      Scalar* pooled = arena.allocate<Scalar>(64 * n4).data();
      nn::max_pool2d<Scalar>(s1, 64, d.h2, d.w2, nn::Pool2dOptions{3, 2, 1}, pooled);
      run_layer1(pooled, d, l, out, layout, arena, scratch, pool);
    }
  }

  /// Multiply-accumulates of one forward pass at H×W (the reference count: every convolution).
  [[nodiscard]] double macs(std::ptrdiff_t H, std::ptrdiff_t W) const noexcept {
    return macs(type_, H, W);
  }
  [[nodiscard]] static double macs(BackboneType type, std::ptrdiff_t H, std::ptrdiff_t W) noexcept {
    const double n2 = static_cast<double>((H / 2) * (W / 2)),
                 n4 = static_cast<double>((H / 4) * (W / 4));
    const double stem = type == BackboneType::clip ? n2 * (3 * 32 * 9 + 32 * 32 * 9 + 32 * 64 * 9)
                                                   : n2 * (3 * 64 * 49);
    const double block0 = n4 * (64 * 64 + 64 * 64 * 9 + 64 * 256 + 64 * 256);
    const double block = n4 * (256 * 64 + 64 * 64 * 9 + 64 * 256);
    return stem + block0 + (type == BackboneType::resnet18 ? 1 : 2) * block;
  }

 private:
  struct Block {
    nn::Conv2d<Scalar> conv1, conv2, conv3;
  };
  struct Dims {
    std::ptrdiff_t h2, w2, h4, w4;
  };
  // Elements of a [C, h, w] buffer that may be stored padded (sized so whatever the layout).
  static std::size_t padded_count(std::ptrdiff_t C, std::ptrdiff_t h, std::ptrdiff_t w) noexcept {
    return to_size(nn::layout_size(nn::FeatureLayout::padded, C, h, w));
  }
  static Dims dims(std::ptrdiff_t H, std::ptrdiff_t W) noexcept {
    return {H / 2, W / 2, H / 4, W / 4};
  }
  // How the activations between layers are stored (nn::handover_layout): the stem's, a = conv1 →
  // conv2 and b = conv2 → conv3. a stays planes on two threads: split over two, reading the 32×32
  // planes in place rather than copying each participant's rows was slower (bench_backbone 2.04
  // → 2.11 ms; 3.58 → 3.53 on one thread).
  struct Layouts {
    nn::FeatureLayout s1, s2, a, b;
  };
  [[nodiscard]] Layouts layouts(std::ptrdiff_t H, std::ptrdiff_t W, int threads) const noexcept {
    using nn::FeatureLayout;
    const Dims d = dims(H, W);
    Layouts l{FeatureLayout::planes, FeatureLayout::planes, FeatureLayout::planes,
              FeatureLayout::planes};
    if (type_ == BackboneType::clip) {
      l.s1 = nn::handover_layout(stem_[0], H, W, stem_[1]);
      l.s2 = nn::handover_layout(stem_[1], d.h2, d.w2, stem_[2]);
    }
    // Every block's convolutions have the same shapes, so block 0's choices hold for all.
    const Block& b0 = blocks_[0];
    if (threads == 1) l.a = nn::handover_layout(b0.conv1, d.h4, d.w4, b0.conv2);
    l.b = nn::handover_layout(b0.conv2, d.h4, d.w4, b0.conv3);
    return l;
  }

  void run_layer1(const Scalar* pooled, const Dims& d, const Layouts& l, Scalar* out,
                  nn::FeatureLayout out_layout, Arena& arena, Span<Scalar> scratch,
                  ThreadPool* pool) const noexcept {
    using nn::Activation;
    using nn::FeatureLayout;
    const auto n4 = to_size(d.h4 * d.w4);
    Scalar* a = arena.allocate<Scalar>(padded_count(64, d.h4, d.w4)).data();
    Scalar* b = arena.allocate<Scalar>(64 * n4).data();
    // Every block's output lands in `out`: block 0's shortcut (the downsample) is written there
    // first; later blocks' shortcut is `out` itself, and conv3 accumulates onto it in place
    // (its input is `b`, so nothing it reads is overwritten).
    const Scalar* in = pooled;
    FeatureLayout in_layout = FeatureLayout::planes;
    for (int i = 0; i < n_blocks_; ++i) {
      const Block& blk = blocks_[i];
      blk.conv1.forward(in, 1, d.h4, d.w4, a, scratch, pool, Activation::relu, false, in_layout,
                        l.a);
      blk.conv2.forward(a, 1, d.h4, d.w4, b, scratch, pool, Activation::relu, false, l.a, l.b);
      if (i == 0) {
        downsample_.forward(in, 1, d.h4, d.w4, out, scratch, pool, Activation::none, false,
                            FeatureLayout::planes, out_layout);
      }
      blk.conv3.forward(b, 1, d.h4, d.w4, out, scratch, pool, Activation::relu,
                        /*accumulate=*/true, l.b, out_layout);
      in = out;
      in_layout = out_layout;
    }
  }

  [[nodiscard]] std::size_t scratch_count(std::ptrdiff_t H, std::ptrdiff_t W,
                                          int threads) const noexcept {
    const Dims d = dims(H, W);
    std::size_t n = stem_[0].scratch_count(H, W, threads);
    if (type_ == BackboneType::clip) {
      n = std::max(n, stem_[1].scratch_count(d.h2, d.w2, threads));
      n = std::max(n, stem_[2].scratch_count(d.h2, d.w2, threads));
    }
    n = std::max(n, downsample_.scratch_count(d.h4, d.w4, threads));
    for (int i = 0; i < n_blocks_; ++i) {
      const Block& b = blocks_[i];
      n = std::max(n, b.conv1.scratch_count(d.h4, d.w4, threads));
      n = std::max(n, b.conv2.scratch_count(d.h4, d.w4, threads));
      n = std::max(n, b.conv3.scratch_count(d.h4, d.w4, threads));
    }
    return n;
  }

  BackboneType type_ = BackboneType::clip;
  int n_blocks_ = 3;
  nn::Conv2d<Scalar> stem_[3];  ///< CLIP: conv1–3; torchvision: conv1 only
  Block blocks_[3];
  nn::Conv2d<Scalar> downsample_;
};

}  // namespace adapt3r::backbone
