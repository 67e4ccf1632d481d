// SPDX-License-Identifier: MIT
// Conv2d, Conv1d and ConvTranspose1d (PyTorch semantics, NCHW / NCT), via our packed GEMM.
//
// Conv2d and Conv1d run as GEMMs: y_g[Cout_g, Ho·Wo] = W_g[Cout_g, Cin_g·kh·kw] · patches, with
// the weights packed once at load and the patch matrix packed on the fly from the image
// (implicit im2col, nn/detail/im2col.hpp): no im2col buffer. 1×1 stride-1 convolutions read
// the image directly as the B operand, packed on the fly from planes or in place from panels;
// stride-1 pad-1 convolutions read a padded input's phase planes in place; any convolution can
// write its output as panels or padded (nn/feature_layout.hpp). The bias, an optional ReLU and
// an optional residual (accumulate into y) are fused into the GEMM's epilogue, so a CLIP
// bottleneck's relu(bn3(conv3(x)) + identity) is one call with BatchNorm folded at load.
#pragma once

#include <cstddef>
#include <string>
#include <vector>

#include "adapt3r/compute/gemm.hpp"
#include "adapt3r/config.hpp"
#include "adapt3r/core/index.hpp"
#include "adapt3r/core/result.hpp"
#include "adapt3r/core/span.hpp"
#include "adapt3r/nn/activations.hpp"
#include "adapt3r/nn/detail/im2col.hpp"
#include "adapt3r/nn/feature_layout.hpp"
#include "adapt3r/nn/norms.hpp"

namespace adapt3r::nn {

/// torch.nn.Conv2d hyper-parameters (zero padding, padding_mode='zeros').
struct Conv2dOptions {
  std::ptrdiff_t in_channels = 1, out_channels = 1;
  std::ptrdiff_t kernel_h = 1, kernel_w = 1;
  std::ptrdiff_t stride_h = 1, stride_w = 1;
  std::ptrdiff_t pad_h = 0, pad_w = 0;
  std::ptrdiff_t dilation_h = 1, dilation_w = 1;
  std::ptrdiff_t groups = 1;

  /// Returns the output height/width for an input height/width (PyTorch's floor formula).
  [[nodiscard]] std::ptrdiff_t out_h(std::ptrdiff_t H) const noexcept {
    return (H + 2 * pad_h - dilation_h * (kernel_h - 1) - 1) / stride_h + 1;
  }
  [[nodiscard]] std::ptrdiff_t out_w(std::ptrdiff_t W) const noexcept {
    return (W + 2 * pad_w - dilation_w * (kernel_w - 1) - 1) / stride_w + 1;
  }
  /// Returns the weight's element count, [out, in/groups, kh, kw].
  [[nodiscard]] std::ptrdiff_t weight_size() const noexcept {
    return out_channels * (in_channels / groups) * kernel_h * kernel_w;
  }
};

/// A 2-D convolution with weights (and folded BatchNorm) packed at load.
/// Thread-safety: forward is const; concurrent calls need distinct scratch buffers.
template <class Scalar>
class Conv2d {
 public:
  Conv2d() = default;

  /// weight [out, in/groups, kh, kw] row-major; bias [out] or empty.
  [[nodiscard]] static Result<Conv2d> create(Span<const Scalar> weight, Span<const Scalar> bias,
                                             const Conv2dOptions& o) {
    const auto& g = o.groups;
    if (o.in_channels <= 0 || o.out_channels <= 0 || g <= 0 || o.in_channels % g != 0 ||
        o.out_channels % g != 0 || o.kernel_h <= 0 || o.kernel_w <= 0 || o.stride_h <= 0 ||
        o.stride_w <= 0 || o.pad_h < 0 || o.pad_w < 0 || o.dilation_h <= 0 || o.dilation_w <= 0) {
      return make_error(ErrorCode::invalid_config, "nn::Conv2d: invalid options");
    }
    if (weight.size() != to_size(o.weight_size())) {
      return make_error(ErrorCode::shape_mismatch,
                        "nn::Conv2d: weight has " + std::to_string(weight.size()) +
                            " values, expected " + std::to_string(o.weight_size()));
    }
    if (!bias.empty() && bias.size() != to_size(o.out_channels)) {
      return make_error(ErrorCode::shape_mismatch,
                        "nn::Conv2d: bias has " + std::to_string(bias.size()) +
                            " values, expected " + std::to_string(o.out_channels));
    }
    Conv2d c;
    c.opt_ = o;
    const std::ptrdiff_t cout_g = o.out_channels / g, K = c.depth();
    c.groups_.reserve(to_size(g));
    for (std::ptrdiff_t gi = 0; gi < g; ++gi) {
      ADAPT3R_TRY(auto p, PackedMatrix<Scalar>::pack_a(weight.data() + gi * cout_g * K, cout_g, K,
                                                       K, Transpose::no));
      c.groups_.push_back(std::move(p));
    }
    c.bias_.assign(bias.begin(), bias.end());
    return c;
  }

  /// As create(), with an eval-mode BatchNorm that follows the convolution folded into it.
  [[nodiscard]] static Result<Conv2d> create_with_batchnorm(
      Span<const Scalar> weight, Span<const Scalar> bias, Span<const Scalar> bn_weight,
      Span<const Scalar> bn_bias, Span<const Scalar> running_mean, Span<const Scalar> running_var,
      double eps, const Conv2dOptions& o) {
    std::vector<Scalar> w(weight.begin(), weight.end());
    std::vector<Scalar> b(to_size(o.out_channels > 0 ? o.out_channels : 0), Scalar(0));
    if (!bias.empty()) {
      if (bias.size() != b.size()) {
        return make_error(ErrorCode::shape_mismatch, "nn::Conv2d: bias size is not out_channels");
      }
      b.assign(bias.begin(), bias.end());
    }
    ADAPT3R_RETURN_IF_ERROR(fold_batchnorm<Scalar>(Span<Scalar>(w), Span<Scalar>(b), bn_weight,
                                                   bn_bias, running_mean, running_var, eps));
    return create(Span<const Scalar>(w), Span<const Scalar>(b), o);
  }

  [[nodiscard]] const Conv2dOptions& options() const noexcept { return opt_; }

  /// Returns the scratch elements forward() needs for H×W inputs on `threads` participants.
  [[nodiscard]] std::size_t scratch_count(std::ptrdiff_t H, std::ptrdiff_t W,
                                          int threads) const noexcept {
    const detail::PhasePlanes geo = planes(H, W);
    const std::size_t t = to_size(threads < 1 ? 1 : threads);
    if (reads_in_place(geo)) {
      return t * detail::PhasePlanesOperand<Scalar, GemmBlocking<Scalar>::NR>{nullptr, geo}
                     .scratch_count();
    }
    return gemm_scratch_count<Scalar>(opt_.out_channels / opt_.groups,
                                      opt_.out_h(H) * opt_.out_w(W), depth(), threads, true, false);
  }

  /// Whether forward() reads an H×W input's patches in place from phase planes (kernels with
  /// several taps whose outputs fill whole GEMM panels) rather than packing them; both read the
  /// same values in the same order, so the result does not depend on it.
  [[nodiscard]] bool reads_patches_in_place(std::ptrdiff_t H, std::ptrdiff_t W) const noexcept {
    return reads_in_place(planes(H, W));
  }

  /// Returns whether forward() accepts an H×W input stored as panels: a 1×1 stride-1 unpadded
  /// ungrouped convolution of at most GemmBlocking::KC input channels, and panels_fit(H·W).
  [[nodiscard]] bool accepts_panels(std::ptrdiff_t H, std::ptrdiff_t W) const noexcept {
    return is_pointwise() && opt_.groups == 1 && opt_.in_channels <= GemmBlocking<Scalar>::KC &&
           panels_fit<Scalar>(H * W);
  }
  /// Returns whether forward() can write the output of an H×W input as panels: an ungrouped
  /// convolution with panels_fit(Ho·Wo).
  [[nodiscard]] bool writes_panels(std::ptrdiff_t H, std::ptrdiff_t W) const noexcept {
    return opt_.groups == 1 && panels_fit<Scalar>(opt_.out_h(H) * opt_.out_w(W));
  }
  /// Returns whether forward() accepts an H×W input stored padded: an ungrouped stride-1,
  /// dilation-1, pad-1 convolution that reads its patches in place (reads_patches_in_place).
  [[nodiscard]] bool accepts_padded(std::ptrdiff_t H, std::ptrdiff_t W) const noexcept {
    const Conv2dOptions& o = opt_;
    return o.groups == 1 && o.stride_h == 1 && o.stride_w == 1 && o.dilation_h == 1 &&
           o.dilation_w == 1 && o.pad_h == 1 && o.pad_w == 1 && reads_in_place(planes(H, W));
  }
  /// Returns whether forward() can write the output of an H×W input padded: an ungrouped
  /// convolution whose output rows are whole GEMM panels (Wo a multiple of NR).
  [[nodiscard]] bool writes_padded(std::ptrdiff_t, std::ptrdiff_t W) const noexcept {
    return opt_.groups == 1 && opt_.out_w(W) % GemmBlocking<Scalar>::NR == 0;
  }

  /// y[batch, out, Ho, Wo] = act(conv(x[batch, in, H, W]) + bias (+ y if accumulate)), x and y
  /// stored in the given layouts (each image of a batch on its own). ReLU is fused; other
  /// activations run as a second pass over y. The values do not depend on the layouts.
  /// A padded y gets its border of zeros written too.
  /// @pre y does not alias x; scratch.size() >= scratch_count(H, W, threads); panels and padded
  /// only where accepts_panels() / writes_panels() / accepts_padded() / writes_padded() say.
  /// No allocation.
  void forward(const Scalar* x, std::ptrdiff_t batch, std::ptrdiff_t H, std::ptrdiff_t W, Scalar* y,
               Span<Scalar> scratch, ThreadPool* pool = nullptr, Activation act = Activation::none,
               bool accumulate = false, FeatureLayout in_layout = FeatureLayout::planes,
               FeatureLayout out_layout = FeatureLayout::planes) const noexcept {
    using B = GemmBlocking<Scalar>;
    const std::ptrdiff_t groups = opt_.groups, cin_g = opt_.in_channels / groups,
                         cout_g = opt_.out_channels / groups;
    const std::ptrdiff_t Ho = opt_.out_h(H), Wo = opt_.out_w(W), K = depth();
    ADAPT3R_ASSERT(Ho >= 1 && Wo >= 1, "nn::Conv2d::forward: input smaller than the kernel");
    const bool panels_in = in_layout == FeatureLayout::panels,
               padded_in = in_layout == FeatureLayout::padded;
    ADAPT3R_ASSERT(!panels_in || accepts_panels(H, W),
                   "nn::Conv2d::forward: this convolution cannot read its input as panels");
    ADAPT3R_ASSERT(!padded_in || accepts_padded(H, W),
                   "nn::Conv2d::forward: this convolution cannot read its input padded");
    ADAPT3R_ASSERT(out_layout != FeatureLayout::panels || writes_panels(H, W),
                   "nn::Conv2d::forward: this convolution cannot write its output as panels");
    ADAPT3R_ASSERT(out_layout != FeatureLayout::padded || writes_padded(H, W),
                   "nn::Conv2d::forward: this convolution cannot write its output padded");
    // Where the GEMM puts y's columns (CColumns): panels are runs of NR, panel p at p·cout·NR;
    // padded rows are runs of Wo, Wo + 2 apart, from the first interior element.
    std::ptrdiff_t ldc = Ho * Wo, y_first = 0;
    adapt3r::detail::CColumns columns;
    if (out_layout == FeatureLayout::panels) {
      ldc = B::NR;
      columns = {B::NR, cout_g * B::NR};
    } else if (out_layout == FeatureLayout::padded) {
      ldc = (Ho + 2) * (Wo + 2);
      columns = {Wo, Wo + 2};
      y_first = Wo + 3;
    }
    const std::ptrdiff_t x_image = layout_size(in_layout, opt_.in_channels, H, W),
                         y_image = layout_size(out_layout, opt_.out_channels, Ho, Wo);
    GemmEpilogue<Scalar> epi;
    epi.accumulate = accumulate;
    epi.activation = act == Activation::relu ? GemmActivation::relu : GemmActivation::none;
    const detail::PhasePlanes geo = planes(H, W);
    const bool in_place = reads_in_place(geo);
    ADAPT3R_ASSERT(scratch.size() >= scratch_count(H, W, pool ? pool->threads() : 1),
                   "nn::Conv2d::forward: scratch too small");
    for (std::ptrdiff_t b = 0; b < batch; ++b) {
      if (out_layout == FeatureLayout::padded)
        zero_border(y + b * y_image, opt_.out_channels, Ho, Wo);
      for (std::ptrdiff_t gi = 0; gi < groups; ++gi) {
        // Groups (planes only) start cin_g·H·W / cout_g·Ho·Wo apart; other layouts have one.
        const Scalar* xg = x + b * x_image + gi * cin_g * H * W;
        Scalar* yg = y + b * y_image + gi * cout_g * Ho * Wo + y_first;
        epi.row_bias = bias_.empty() ? nullptr : bias_.data() + gi * cout_g;
        const auto a = adapt3r::detail::prepacked<Scalar, B::MR>(groups_[to_size(gi)]);
        adapt3r::detail::with_panel_width<Scalar>(Ho * Wo, [&](auto width) {
          constexpr int R = decltype(width)::value;
          const auto run = [&](const auto& bop) {
            adapt3r::detail::gemm_run(cout_g, Ho * Wo, K, a, bop, yg, ldc, epi, scratch, pool,
                                      columns);
          };
          if (panels_in) {
            // panels_fit makes H·W >= NR, so the width is NR; K <= KC makes the panels one
            // K block, as a PackedMatrix's.
            if constexpr (R == B::NR) run(adapt3r::detail::PrepackedOperand<Scalar, R>{xg, H * W});
          } else if (in_place) {
            run(detail::PhasePlanesOperand<Scalar, R>{xg, geo, padded_in});
          } else if (is_pointwise()) {
            run(adapt3r::detail::StridedOperand<Scalar, R>{xg, 1, H * W, H * W});
          } else {
            run(detail::Im2colOperand<Scalar, R>{xg, geo});
          }
        });
      }
    }
    if (act != Activation::none && act != Activation::relu) {  // each maps a border's 0 to 0
      apply_activation(act, Span<Scalar>(y, to_size(batch * y_image)), pool);
    }
  }

 private:
  [[nodiscard]] std::ptrdiff_t depth() const noexcept {
    return opt_.in_channels / opt_.groups * opt_.kernel_h * opt_.kernel_w;
  }
  [[nodiscard]] detail::PhasePlanes planes(std::ptrdiff_t H, std::ptrdiff_t W) const noexcept {
    return {opt_.in_channels / opt_.groups,
            H,
            W,
            opt_.kernel_h,
            opt_.kernel_w,
            opt_.stride_h,
            opt_.stride_w,
            opt_.pad_h,
            opt_.pad_w,
            opt_.dilation_h,
            opt_.dilation_w,
            opt_.out_h(H),
            opt_.out_w(W)};
  }
  // Patches of kernels with several taps are read in place from phase planes (a copy of the
  // input, without im2col's kh·kw-fold repetition) whenever whole panels of the GEMM's panel
  // width fit them. 1×1 kernels read each input value once either way; packing them measured
  // faster than reading the rows of a power-of-two-sized image in place (cache set conflicts).
  [[nodiscard]] bool reads_in_place(const detail::PhasePlanes& g) const noexcept {
    if (opt_.kernel_h * opt_.kernel_w == 1) return false;
    bool fit = false;
    adapt3r::detail::with_panel_width<Scalar>(
        g.Ho * g.Wo, [&](auto width) { fit = g.panels_fit(decltype(width)::value); });
    return fit;
  }
  // The border of each of C padded (H + 2)×(W + 2) planes: rows 0 and H + 1, columns 0, W + 1.
  static void zero_border(Scalar* y, std::ptrdiff_t C, std::ptrdiff_t H,
                          std::ptrdiff_t W) noexcept {
    const std::ptrdiff_t pitch = W + 2;
    for (std::ptrdiff_t c = 0; c < C; ++c) {
      Scalar* p = y + c * (H + 2) * pitch;
      for (std::ptrdiff_t x = 0; x < pitch; ++x) p[x] = p[(H + 1) * pitch + x] = Scalar(0);
      for (std::ptrdiff_t r = 1; r <= H; ++r) p[r * pitch] = p[r * pitch + W + 1] = Scalar(0);
    }
  }
  [[nodiscard]] bool is_pointwise() const noexcept {
    return opt_.kernel_h == 1 && opt_.kernel_w == 1 && opt_.stride_h == 1 && opt_.stride_w == 1 &&
           opt_.pad_h == 0 && opt_.pad_w == 0;
  }

  Conv2dOptions opt_;
  std::vector<PackedMatrix<Scalar>> groups_;
  std::vector<Scalar> bias_;
};

/// Returns the layout `from` hands the output of an H×W input to `to` in: panels where `from`
/// can write and `to` read them, else padded where both can, else planes. The values do not
/// depend on it; panels save `to` its packing, padded its copy into phase planes.
template <class Scalar>
[[nodiscard]] FeatureLayout handover_layout(const Conv2d<Scalar>& from, std::ptrdiff_t H,
                                            std::ptrdiff_t W, const Conv2d<Scalar>& to) noexcept {
  const std::ptrdiff_t Ho = from.options().out_h(H), Wo = from.options().out_w(W);
  if (from.writes_panels(H, W) && to.accepts_panels(Ho, Wo)) return FeatureLayout::panels;
  if (from.writes_padded(H, W) && to.accepts_padded(Ho, Wo)) return FeatureLayout::padded;
  return FeatureLayout::planes;
}

/// torch.nn.Conv1d hyper-parameters.
struct Conv1dOptions {
  std::ptrdiff_t in_channels = 1, out_channels = 1, kernel = 1, stride = 1, padding = 0,
                 dilation = 1, groups = 1;
  [[nodiscard]] std::ptrdiff_t out_length(std::ptrdiff_t T) const noexcept {
    return (T + 2 * padding - dilation * (kernel - 1) - 1) / stride + 1;
  }
  [[nodiscard]] Conv2dOptions as_2d() const noexcept {
    Conv2dOptions o;
    o.in_channels = in_channels;
    o.out_channels = out_channels;
    o.kernel_w = kernel;
    o.stride_w = stride;
    o.pad_w = padding;
    o.dilation_w = dilation;
    o.groups = groups;
    return o;
  }
};

/// A 1-D convolution on [batch, channels, T]: a Conv2d with a 1×k kernel on a 1×T image.
template <class Scalar>
class Conv1d {
 public:
  Conv1d() = default;

  /// weight [out, in/groups, k] row-major; bias [out] or empty.
  [[nodiscard]] static Result<Conv1d> create(Span<const Scalar> weight, Span<const Scalar> bias,
                                             const Conv1dOptions& o) {
    ADAPT3R_TRY(auto c, Conv2d<Scalar>::create(weight, bias, o.as_2d()));
    Conv1d r;
    r.conv_ = std::move(c);
    r.opt_ = o;
    return r;
  }

  [[nodiscard]] const Conv1dOptions& options() const noexcept { return opt_; }
  [[nodiscard]] std::size_t scratch_count(std::ptrdiff_t T, int threads) const noexcept {
    return conv_.scratch_count(1, T, threads);
  }
  /// y[batch, out, T_out] = act(conv1d(x[batch, in, T]) + bias (+ y if accumulate)).
  void forward(const Scalar* x, std::ptrdiff_t batch, std::ptrdiff_t T, Scalar* y,
               Span<Scalar> scratch, ThreadPool* pool = nullptr, Activation act = Activation::none,
               bool accumulate = false) const noexcept {
    conv_.forward(x, batch, 1, T, y, scratch, pool, act, accumulate);
  }

 private:
  Conv2d<Scalar> conv_;
  Conv1dOptions opt_;
};

/// torch.nn.ConvTranspose1d hyper-parameters (groups = 1, dilation 1).
struct ConvTranspose1dOptions {
  std::ptrdiff_t in_channels = 1, out_channels = 1, kernel = 1, stride = 1, padding = 0,
                 output_padding = 0;
  /// Returns (T - 1)·stride - 2·padding + kernel + output_padding (PyTorch's formula).
  [[nodiscard]] std::ptrdiff_t out_length(std::ptrdiff_t T) const noexcept {
    return (T - 1) * stride - 2 * padding + kernel + output_padding;
  }
};

/// A transposed 1-D convolution (DP's Upsample1d: [Cin, Cout, 4], stride 2, padding 1):
/// y[o, t·s + k - p] += Σ_i w[i, o, k]·x[i, t], plus bias. Computed as one GEMM into a
/// [Cout·k, T] column buffer (in the scratch) and a deterministic scatter over (o, k, t).
template <class Scalar>
class ConvTranspose1d {
 public:
  ConvTranspose1d() = default;

  /// weight [in, out, k] row-major (PyTorch's layout for transposed convolutions); bias [out] or empty.
  [[nodiscard]] static Result<ConvTranspose1d> create(Span<const Scalar> weight,
                                                      Span<const Scalar> bias,
                                                      const ConvTranspose1dOptions& o) {
    if (o.in_channels <= 0 || o.out_channels <= 0 || o.kernel <= 0 || o.stride <= 0 ||
        o.padding < 0 || o.output_padding < 0 || o.output_padding >= o.stride) {
      return make_error(ErrorCode::invalid_config, "nn::ConvTranspose1d: invalid options");
    }
    const std::ptrdiff_t M = o.out_channels * o.kernel;
    if (weight.size() != to_size(o.in_channels * M)) {
      return make_error(ErrorCode::shape_mismatch,
                        "nn::ConvTranspose1d: weight has " + std::to_string(weight.size()) +
                            " values, expected " + std::to_string(o.in_channels * M));
    }
    if (!bias.empty() && bias.size() != to_size(o.out_channels)) {
      return make_error(ErrorCode::shape_mismatch,
                        "nn::ConvTranspose1d: bias size is not out_channels");
    }
    // A[(o, k), i] = w[i, o, k]: the stored [in, out·k] matrix, transposed.
    ADAPT3R_TRY(auto p,
                PackedMatrix<Scalar>::pack_a(weight.data(), M, o.in_channels, M, Transpose::yes));
    ConvTranspose1d c;
    c.weight_ = std::move(p);
    c.bias_.assign(bias.begin(), bias.end());
    c.opt_ = o;
    return c;
  }

  [[nodiscard]] const ConvTranspose1dOptions& options() const noexcept { return opt_; }

  /// Returns the scratch elements forward() needs for length-T inputs on `threads` participants.
  [[nodiscard]] std::size_t scratch_count(std::ptrdiff_t T, int threads) const noexcept {
    return cols_size(T) + gemm_scratch_count<Scalar>(opt_.out_channels * opt_.kernel, T,
                                                     opt_.in_channels, threads, true, false);
  }

  /// y[batch, out, T_out] = convtranspose1d(x[batch, in, T]) + bias. No allocation.
  void forward(const Scalar* x, std::ptrdiff_t batch, std::ptrdiff_t T, Scalar* y,
               Span<Scalar> scratch, ThreadPool* pool = nullptr) const noexcept {
    const std::ptrdiff_t Co = opt_.out_channels, k = opt_.kernel, To = opt_.out_length(T);
    ADAPT3R_ASSERT(scratch.size() >= scratch_count(T, pool ? pool->threads() : 1),
                   "nn::ConvTranspose1d::forward: scratch too small");
    Scalar* cols = scratch.data();
    const Span<Scalar> gemm_scratch = scratch.subspan(cols_size(T), scratch.size() - cols_size(T));
    const GemmEpilogue<Scalar> epi;
    for (std::ptrdiff_t b = 0; b < batch; ++b) {
      gemm<Scalar>(weight_, T, x + b * opt_.in_channels * T, T, Transpose::no, cols, T, epi,
                   gemm_scratch, pool);
      Scalar* yb = y + b * Co * To;
      for (std::ptrdiff_t o = 0; o < Co; ++o) {
        const Scalar bo = bias_.empty() ? Scalar(0) : bias_[to_size(o)];
        for (std::ptrdiff_t t = 0; t < To; ++t) yb[o * To + t] = bo;
        for (std::ptrdiff_t kk = 0; kk < k; ++kk) {
          const Scalar* c = cols + (o * k + kk) * T;
          for (std::ptrdiff_t t = 0; t < T; ++t) {
            const std::ptrdiff_t to = t * opt_.stride + kk - opt_.padding;
            if (to >= 0 && to < To) yb[o * To + to] += c[t];
          }
        }
      }
    }
  }

 private:
  [[nodiscard]] std::size_t cols_size(std::ptrdiff_t T) const noexcept {
    return align_workspace(to_size(opt_.out_channels * opt_.kernel * T) * sizeof(Scalar)) /
           sizeof(Scalar);
  }

  PackedMatrix<Scalar> weight_;
  std::vector<Scalar> bias_;
  ConvTranspose1dOptions opt_;
};

}  // namespace adapt3r::nn
