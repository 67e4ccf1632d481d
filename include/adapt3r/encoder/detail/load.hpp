// SPDX-License-Identifier: MIT
// Loading helpers shared by the encoder's small modules: Linear and LayerNorm from a WeightStore.
#pragma once

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "adapt3r/core/result.hpp"
#include "adapt3r/core/span.hpp"
#include "adapt3r/model/weight_store.hpp"
#include "adapt3r/nn/linear.hpp"
#include "adapt3r/nn/norms.hpp"

namespace adapt3r::encoder::detail {

using Index = std::ptrdiff_t;

inline std::vector<std::uint64_t> shape(Index a) { return {static_cast<std::uint64_t>(a)}; }
inline std::vector<std::uint64_t> shape(Index a, Index b) {
  return {static_cast<std::uint64_t>(a), static_cast<std::uint64_t>(b)};
}

/// Reads `<prefix>weight` [out, in] and `<prefix>bias` [out] (torch.nn.Linear's names).
template <class Scalar>
struct LinearWeights {
  std::vector<Scalar> weight, bias;
};

template <class Scalar>
[[nodiscard]] Result<LinearWeights<Scalar>> read_linear(model::WeightStore& ws, const std::string& prefix,
                                                        Index in, Index out) {
  auto w = ws.load_vector<Scalar>(prefix + "weight", shape(out, in));
  if (!w) return w.error();
  auto b = ws.load_vector<Scalar>(prefix + "bias", shape(out));
  if (!b) return b.error();
  return LinearWeights<Scalar>{std::move(w).value(), std::move(b).value()};
}

template <class Scalar>
[[nodiscard]] Result<nn::Linear<Scalar>> load_linear(model::WeightStore& ws, const std::string& prefix, Index in,
                                                     Index out) {
  auto lw = read_linear<Scalar>(ws, prefix, in, out);
  if (!lw) return lw.error();
  const auto& v = lw.value();
  return nn::Linear<Scalar>::create(Span<const Scalar>(v.weight.data(), v.weight.size()),
                                    Span<const Scalar>(v.bias.data(), v.bias.size()), in, out);
}

/// torch.nn.LayerNorm(features) with its default eps 1e-5: `<prefix>weight`, `<prefix>bias`.
template <class Scalar>
[[nodiscard]] Result<nn::LayerNorm<Scalar>> load_layer_norm(model::WeightStore& ws, const std::string& prefix,
                                                            Index features) {
  auto g = ws.load_vector<Scalar>(prefix + "weight", shape(features));
  if (!g) return g.error();
  auto b = ws.load_vector<Scalar>(prefix + "bias", shape(features));
  if (!b) return b.error();
  return nn::LayerNorm<Scalar>::create(features, Span<const Scalar>(g.value().data(), g.value().size()),
                                       Span<const Scalar>(b.value().data(), b.value().size()));
}

/// Returns true if every value is finite; otherwise zeroes them all (our "no NaN leaks out" rule).
template <class Scalar>
[[nodiscard]] inline bool finite_or_zero(Scalar* x, std::size_t n) noexcept {
  bool finite = true;
  for (std::size_t i = 0; i < n; ++i) finite = finite && std::isfinite(x[i]);
  if (!finite)
    for (std::size_t i = 0; i < n; ++i) x[i] = Scalar(0);
  return finite;
}

}  // namespace adapt3r::encoder::detail
