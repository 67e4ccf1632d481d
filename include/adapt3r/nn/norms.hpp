// SPDX-License-Identifier: MIT
// LayerNorm and GroupNorm (forward, biased variance), and BatchNorm folded into a convolution.
#pragma once

#include <cmath>
#include <cstddef>
#include <string>
#include <vector>

#include "adapt3r/config.hpp"
#include "adapt3r/core/finite.hpp"
#include "adapt3r/core/index.hpp"
#include "adapt3r/core/result.hpp"
#include "adapt3r/core/span.hpp"

namespace adapt3r::nn {

namespace detail {
/// Mean and 1/sqrt(var + eps) of n values (two passes: the mean first, then the centred squares,
/// which keeps float error at ~1e-7 where a one-pass Σx² would cancel).
template <class Scalar>
inline void moments(const Scalar* x, std::size_t n, std::size_t stride_runs, std::size_t run,
                    std::size_t run_stride, Scalar eps, Scalar& mean, Scalar& rstd) noexcept {
  Scalar sum = 0;
  for (std::size_t r = 0; r < stride_runs; ++r) {
    const Scalar* p = x + r * run_stride;
    for (std::size_t i = 0; i < run; ++i) sum += p[i];
  }
  mean = sum / static_cast<Scalar>(n);
  Scalar sq = 0;
  for (std::size_t r = 0; r < stride_runs; ++r) {
    const Scalar* p = x + r * run_stride;
    for (std::size_t i = 0; i < run; ++i) {
      const Scalar d = p[i] - mean;
      sq += d * d;
    }
  }
  rstd = Scalar(1) / std::sqrt(sq / static_cast<Scalar>(n) + eps);
}
}  // namespace detail

/// torch.nn.LayerNorm over the last dimension: y = (x - μ)/√(σ² + eps)·γ + β, biased σ².
template <class Scalar>
class LayerNorm {
 public:
  LayerNorm() = default;

  /// gamma/beta: `features` values each (empty spans = elementwise_affine=False).
  [[nodiscard]] static Result<LayerNorm> create(std::ptrdiff_t features, Span<const Scalar> gamma,
                                                Span<const Scalar> beta,
                                                Scalar eps = Scalar(1e-5)) {
    const auto f = to_size(features);
    if (features <= 0 || (!gamma.empty() && gamma.size() != f) ||
        (!beta.empty() && beta.size() != f)) {
      return make_error(ErrorCode::shape_mismatch, "nn::LayerNorm: gamma/beta must have " +
                                                       std::to_string(features) + " values");
    }
    LayerNorm n;
    n.features_ = features;
    n.gamma_.assign(f, Scalar(1));
    n.beta_.assign(f, Scalar(0));
    if (!gamma.empty()) n.gamma_.assign(gamma.begin(), gamma.end());
    if (!beta.empty()) n.beta_.assign(beta.begin(), beta.end());
    n.eps_ = eps;
    return n;
  }

  [[nodiscard]] std::ptrdiff_t features() const noexcept { return features_; }

  /// Normalises each of `rows` rows of x [rows, features] into y (y == x allowed). No allocation.
  void forward(const Scalar* x, std::ptrdiff_t rows, Scalar* y) const noexcept {
    const auto f = to_size(features_);
    for (std::ptrdiff_t r = 0; r < rows; ++r) {
      const Scalar* xr = x + to_size(r) * f;
      Scalar* yr = y + to_size(r) * f;
      Scalar mean, rstd;
      detail::moments(xr, f, 1, f, 0, eps_, mean, rstd);
      for (std::size_t i = 0; i < f; ++i) yr[i] = (xr[i] - mean) * rstd * gamma_[i] + beta_[i];
    }
  }

 private:
  std::vector<Scalar> gamma_, beta_;
  std::ptrdiff_t features_ = 0;
  Scalar eps_ = Scalar(1e-5);
};

/// torch.nn.GroupNorm(groups, channels) on one sample [channels, spatial] (channels-first):
/// group g normalises channels [g·C/G, (g+1)·C/G) over all positions, then a per-channel affine.
template <class Scalar>
class GroupNorm {
 public:
  GroupNorm() = default;

  [[nodiscard]] static Result<GroupNorm> create(std::ptrdiff_t groups, std::ptrdiff_t channels,
                                                Span<const Scalar> gamma, Span<const Scalar> beta,
                                                Scalar eps = Scalar(1e-5)) {
    const auto c = to_size(channels);
    if (groups <= 0 || channels <= 0 || channels % groups != 0) {
      return make_error(ErrorCode::invalid_config, "nn::GroupNorm: " + std::to_string(channels) +
                                                       " channels do not split into " +
                                                       std::to_string(groups) + " groups");
    }
    if ((!gamma.empty() && gamma.size() != c) || (!beta.empty() && beta.size() != c)) {
      return make_error(ErrorCode::shape_mismatch, "nn::GroupNorm: gamma/beta must have " +
                                                       std::to_string(channels) + " values");
    }
    GroupNorm n;
    n.groups_ = groups;
    n.channels_ = channels;
    n.gamma_.assign(c, Scalar(1));
    n.beta_.assign(c, Scalar(0));
    if (!gamma.empty()) n.gamma_.assign(gamma.begin(), gamma.end());
    if (!beta.empty()) n.beta_.assign(beta.begin(), beta.end());
    n.eps_ = eps;
    return n;
  }

  /// Normalises x [batch, channels, spatial] into y (y == x allowed). No allocation.
  void forward(const Scalar* x, std::ptrdiff_t batch, std::ptrdiff_t spatial,
               Scalar* y) const noexcept {
    const auto n = to_size(channels_) * to_size(spatial);
    for (std::ptrdiff_t b = 0; b < batch; ++b)
      forward_groups(x + to_size(b) * n, spatial, y + to_size(b) * n, 0, groups_,
                     [](std::ptrdiff_t, std::ptrdiff_t, Scalar*) {});
  }

  /// Normalises groups [g_begin, g_end) of one sample x [channels, spatial] into y (y == x
  /// allowed) and calls post(c0, c1, y + c0·spatial) after each group, with its channels
  /// [c0, c1), in group order, so that elementwise work after the norm finds the values in L1
  /// and runs over the whole group (one channel's values are few: 2 to 16 in Diffusion Policy).
  /// The groups are independent, so splitting [0, groups()) gives the same bits where the same
  /// code runs every part. No allocation.
  template <class Post>
  void forward_groups(const Scalar* x, std::ptrdiff_t spatial, Scalar* y, std::ptrdiff_t g_begin,
                      std::ptrdiff_t g_end, Post&& post) const noexcept {
    const auto cg = to_size(channels_ / groups_);
    const auto t = to_size(spatial);
    for (auto g = to_size(g_begin); g < to_size(g_end); ++g) {
      const std::size_t c0 = g * cg;
      Scalar mean, rstd;
      // The group's channels are contiguous, so its cg·t values are one run.
      detail::moments(x + c0 * t, cg * t, 1, cg * t, 0, eps_, mean, rstd);
      for (std::size_t c = c0; c < c0 + cg; ++c) {
        const Scalar a = gamma_[c], bta = beta_[c];
        const Scalar* xc = x + c * t;
        Scalar* yc = y + c * t;
        for (std::size_t i = 0; i < t; ++i) yc[i] = (xc[i] - mean) * rstd * a + bta;
      }
      post(static_cast<std::ptrdiff_t>(c0), static_cast<std::ptrdiff_t>(c0 + cg), y + c0 * t);
    }
  }

  [[nodiscard]] std::ptrdiff_t groups() const noexcept { return groups_; }

 private:
  std::vector<Scalar> gamma_, beta_;
  std::ptrdiff_t groups_ = 1, channels_ = 0;
  Scalar eps_ = Scalar(1e-5);
};

namespace detail {
[[nodiscard]] inline VoidResult fold_batchnorm_check(std::size_t weight_size,
                                                     std::size_t out_channels,
                                                     std::size_t bias_size, std::size_t gamma_size,
                                                     std::size_t beta_size, std::size_t mean_size,
                                                     std::size_t var_size) {
  if (out_channels == 0 || weight_size % out_channels != 0 || bias_size != out_channels ||
      gamma_size != out_channels || beta_size != out_channels || mean_size != out_channels ||
      var_size != out_channels) {
    return make_error(ErrorCode::shape_mismatch,
                      "nn::fold_batchnorm: BatchNorm parameters must have " +
                          std::to_string(out_channels) + " values each and divide the weight");
  }
  return Ok{};
}

}  // namespace detail

/// Folds an eval-mode BatchNorm that follows a convolution into that convolution, in place:
/// s = γ/√(var + eps), w'[o, ...] = w[o, ...]·s[o], b'[o] = (b[o] - mean[o])·s[o] + β[o]
/// (b = 0 for a bias-free convolution). Computed in double and rounded once, so the folded
/// weights are as close to the exact product as Scalar allows.
/// @param weight  [out_channels, per_channel] (any trailing shape, flattened)
/// @param bias    out_channels values, overwritten with b' (pass the conv's bias, or zeros)
template <class Scalar>
[[nodiscard]] VoidResult fold_batchnorm(Span<Scalar> weight, Span<Scalar> bias,
                                        Span<const Scalar> gamma, Span<const Scalar> beta,
                                        Span<const Scalar> running_mean,
                                        Span<const Scalar> running_var, double eps = 1e-5) {
  const std::size_t oc = bias.size();
  auto ok = detail::fold_batchnorm_check(weight.size(), oc, bias.size(), gamma.size(), beta.size(),
                                         running_mean.size(), running_var.size());
  if (!ok) return ok;
  const std::size_t per = weight.size() / oc;
  if (!(eps > 0.0) || !std::isfinite(eps))
    return make_error(ErrorCode::invalid_config,
                      "nn::fold_batchnorm: eps = " + exact_text(eps) + " must be positive");
  for (std::size_t o = 0; o < oc; ++o) {
    // A variance below zero makes √(var + eps) NaN or a division by zero: refused, as is a fold
    // of finite parameters that overflows Scalar (NaN/inf parameters stay the forward pass's
    // non_finite status, as for any other weight).
    if (running_var[o] < Scalar(0))
      return make_error(ErrorCode::invalid_config,
                        "nn::fold_batchnorm: running_var[" + std::to_string(o) +
                            "] = " + exact_text(running_var[o]) + " is negative");
    const bool finite_in = std::isfinite(gamma[o]) && std::isfinite(beta[o]) &&
                           std::isfinite(running_mean[o]) && std::isfinite(running_var[o]) &&
                           std::isfinite(bias[o]) && all_finite(weight.data() + o * per, per);
    const double s =
        static_cast<double>(gamma[o]) / std::sqrt(static_cast<double>(running_var[o]) + eps);
    for (std::size_t i = 0; i < per; ++i) {
      weight[o * per + i] = static_cast<Scalar>(static_cast<double>(weight[o * per + i]) * s);
    }
    bias[o] = static_cast<Scalar>(
        (static_cast<double>(bias[o]) - static_cast<double>(running_mean[o])) * s +
        static_cast<double>(beta[o]));
    if (finite_in && !(std::isfinite(bias[o]) && all_finite(weight.data() + o * per, per)))
      return make_error(ErrorCode::invalid_config,
                        "nn::fold_batchnorm: channel " + std::to_string(o) + " (gamma = " +
                            exact_text(gamma[o]) + ", running_var = " + exact_text(running_var[o]) +
                            ") folds to a value beyond the range of the scalar type");
  }
  return Ok{};
}

}  // namespace adapt3r::nn
