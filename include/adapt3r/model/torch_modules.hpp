// SPDX-License-Identifier: MIT
// Reading torch.nn modules from a model file: the tensor names and shapes of nn.Linear,
// nn.LayerNorm, nn.GroupNorm, nn.Conv2d (and any layer's weight + bias) and nn.MultiheadAttention
// under a state_dict prefix,
// and the size readers of a module's configuration. Every part (encoder, backbone, heads) loads
// through these, so a missing or misshaped tensor reads the same everywhere.
#pragma once

#include <cstddef>
#include <cstdint>
#include <initializer_list>
#include <string>
#include <utility>
#include <vector>

#include "adapt3r/core/result.hpp"
#include "adapt3r/core/span.hpp"
#include "adapt3r/model/config_reader.hpp"
#include "adapt3r/model/weight_store.hpp"
#include "adapt3r/nn/attention.hpp"
#include "adapt3r/nn/conv.hpp"
#include "adapt3r/nn/linear.hpp"
#include "adapt3r/nn/norms.hpp"

namespace adapt3r::model {

/// A tensor shape from signed sizes (the modules' Index), e.g. tensor_shape(out, in).
/// @pre every size >= 0 (sizes come from validated configurations)
template <class... Sizes>
[[nodiscard]] std::vector<std::uint64_t> tensor_shape(Sizes... sizes) {
  return {static_cast<std::uint64_t>(sizes)...};
}

/// The weight [out, in (, k...)] and bias [out] of a torch layer, as loaded.
template <class Scalar>
struct LayerWeights {
  std::vector<Scalar> weight, bias;
  [[nodiscard]] Span<const Scalar> w() const noexcept { return {weight.data(), weight.size()}; }
  [[nodiscard]] Span<const Scalar> b() const noexcept { return {bias.data(), bias.size()}; }
};

/// Whether a layer has the `<prefix>bias` tensor (torch's `bias=False` leaves it out).
enum class Bias { yes, no };

/// Reads `<prefix>weight` with `weight_shape` and, with Bias::yes, `<prefix>bias` [weight_shape[0]].
template <class Scalar>
[[nodiscard]] Result<LayerWeights<Scalar>> read_layer(
    WeightStore& ws, const std::string& prefix, const std::vector<std::uint64_t>& weight_shape,
    Bias bias = Bias::yes) {
  LayerWeights<Scalar> l;
  ADAPT3R_TRY(l.weight, ws.load_vector<Scalar>(prefix + "weight", weight_shape));
  if (bias == Bias::yes) {
    ADAPT3R_TRY(l.bias, ws.load_vector<Scalar>(prefix + "bias", {weight_shape[0]}));
  }
  return l;
}

/// torch.nn.Linear(in, out): `<prefix>weight` [out, in], `<prefix>bias` [out] (zeros with Bias::no).
template <class Scalar>
[[nodiscard]] Result<nn::Linear<Scalar>> load_linear(WeightStore& ws, const std::string& prefix,
                                                     std::ptrdiff_t in, std::ptrdiff_t out,
                                                     Bias bias = Bias::yes) {
  ADAPT3R_TRY(auto l, read_layer<Scalar>(ws, prefix, tensor_shape(out, in), bias));
  return nn::Linear<Scalar>::create(l.w(), l.b(), in, out);
}

/// torch.nn.LayerNorm(features) with its default eps 1e-5: `<prefix>weight`, `<prefix>bias`.
template <class Scalar>
[[nodiscard]] Result<nn::LayerNorm<Scalar>> load_layer_norm(WeightStore& ws,
                                                            const std::string& prefix,
                                                            std::ptrdiff_t features) {
  ADAPT3R_TRY(auto l, read_layer<Scalar>(ws, prefix, tensor_shape(features)));
  return nn::LayerNorm<Scalar>::create(features, l.w(), l.b());
}

/// torch.nn.GroupNorm(groups, channels) with its default eps 1e-5.
template <class Scalar>
[[nodiscard]] Result<nn::GroupNorm<Scalar>> load_group_norm(WeightStore& ws,
                                                            const std::string& prefix,
                                                            std::ptrdiff_t channels,
                                                            std::ptrdiff_t groups) {
  ADAPT3R_TRY(auto l, read_layer<Scalar>(ws, prefix, tensor_shape(channels)));
  return nn::GroupNorm<Scalar>::create(groups, channels, l.w(), l.b());
}

/// The weight shape of torch.nn.Conv2d with options `o`: [out, in / groups, kh, kw].
[[nodiscard]] inline std::vector<std::uint64_t> conv2d_weight_shape(const nn::Conv2dOptions& o) {
  return tensor_shape(o.out_channels, o.groups > 0 ? o.in_channels / o.groups : 0, o.kernel_h,
                      o.kernel_w);
}

/// torch.nn.Conv2d with options `o`: `<prefix>weight` and, with Bias::yes, `<prefix>bias`.
template <class Scalar>
[[nodiscard]] Result<nn::Conv2d<Scalar>> load_conv2d(WeightStore& ws, const std::string& prefix,
                                                     const nn::Conv2dOptions& o,
                                                     Bias bias = Bias::yes) {
  ADAPT3R_TRY(auto l, read_layer<Scalar>(ws, prefix, conv2d_weight_shape(o), bias));
  return nn::Conv2d<Scalar>::create(l.w(), l.b(), o);
}

/// torch.nn.MultiheadAttention(E, heads)'s four tensors under `prefix` (in_proj_weight [3E, E],
/// in_proj_bias [3E], out_proj.weight [E, E], out_proj.bias [E]).
template <class Scalar>
[[nodiscard]] Result<nn::MultiheadAttention<Scalar>> load_multihead_attention(
    WeightStore& ws, const std::string& prefix, std::ptrdiff_t E, std::ptrdiff_t heads) {
  ADAPT3R_TRY(auto in, read_layer<Scalar>(ws, prefix + "in_proj_", tensor_shape(3 * E, E)));
  ADAPT3R_TRY(auto out, read_layer<Scalar>(ws, prefix + "out_proj.", tensor_shape(E, E)));
  return nn::MultiheadAttention<Scalar>::create(in.w(), in.b(), out.w(), out.b(), E, heads);
}

/// Reads each named size of a module's config as an integer in [1, 2^16].
[[nodiscard]] inline VoidResult read_sizes(
    const ConfigReader& cfg,
    std::initializer_list<std::pair<const char*, std::ptrdiff_t*>> fields) {
  for (const auto& [name, field] : fields) {
    ADAPT3R_TRY(auto v, cfg.integer(name, 1, 1 << 16));
    *field = static_cast<std::ptrdiff_t>(v);
  }
  return Ok{};
}

/// An invalid_config error on `divisor_key` unless `divisor` divides `dividend` (attention heads).
[[nodiscard]] inline VoidResult check_divides(const ConfigReader& cfg, const char* divisor_key,
                                              std::ptrdiff_t divisor, const char* dividend_key,
                                              std::ptrdiff_t dividend) {
  if (dividend % divisor == 0) return Ok{};
  return cfg.invalid(divisor_key, std::string("must divide ") + dividend_key + " (" +
                                      std::to_string(dividend) + "), got " +
                                      std::to_string(divisor));
}

}  // namespace adapt3r::model
