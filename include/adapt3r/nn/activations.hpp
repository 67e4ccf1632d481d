// SPDX-License-Identifier: MIT
// Element-wise activations with PyTorch's definitions: ReLU, GELU (erf and tanh), Mish, SiLU.
#pragma once

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <type_traits>

#include "adapt3r/compute/thread_pool.hpp"
#include "adapt3r/core/span.hpp"
#include "adapt3r/nn/detail/fdlibm_tanh.hpp"

namespace adapt3r::nn {

/// The activations the supported models use.
enum class Activation : std::uint8_t {
  none,
  relu,       ///< max(x, 0)
  gelu_erf,   ///< x·½(1 + erf(x/√2)): torch.nn.GELU() (approximate='none'), the exact form
  gelu_tanh,  ///< ½x(1 + tanh(√(2/π)(x + 0.044715x³))): GELU(approximate='tanh'), BAKU's GPT
  mish,       ///< x·tanh(log1p(eˣ)): torch.nn.Mish (no softplus threshold, as PyTorch's kernel)
  silu,       ///< x/(1 + e⁻ˣ): torch.nn.SiLU
};

/// Returns max(x, 0) (NaN stays NaN, as torch.relu).
template <class Scalar>
[[nodiscard]] inline Scalar relu(Scalar x) noexcept {
  return x < Scalar(0) ? Scalar(0) : x;
}

/// Returns x·½(1 + erf(x·(1/√2))), PyTorch's evaluation order.
template <class Scalar>
[[nodiscard]] inline Scalar gelu_erf(Scalar x) noexcept {
  const Scalar inv_sqrt2 = static_cast<Scalar>(0.70710678118654752440);
  return x * Scalar(0.5) * (Scalar(1) + std::erf(x * inv_sqrt2));
}

/// x[i] = tanh(x[i]) for i < n; for float with the same bits on every platform (GCC and clang):
/// fdlibm's tanhf, which glibc 2.36 returns, vectorised in detail/fdlibm_tanh.hpp. Other types:
/// the platform's std::tanh. Never allocates.
template <class Scalar>
inline void tanh_in_place(Scalar* x, std::size_t n) noexcept {
  if constexpr (std::is_same_v<Scalar, float>) {
    detail::fdlibm_tanh(x, x, n);
  } else {
    for (std::size_t i = 0; i < n; ++i) x[i] = std::tanh(x[i]);
  }
}

/// tanh(x), as tanh_in_place.
template <class Scalar>
[[nodiscard]] inline Scalar tanh(Scalar x) noexcept {
  tanh_in_place(&x, 1);
  return x;
}

/// β(x + κx³), the argument of gelu_tanh's tanh.
template <class Scalar>
[[nodiscard]] inline Scalar gelu_tanh_argument(Scalar x) noexcept {
  const Scalar beta = static_cast<Scalar>(1.41421356237309504880 * 1.12837916709551257390 * 0.5);
  const Scalar kappa = static_cast<Scalar>(0.044715);
  return beta * (x + kappa * x * x * x);
}

/// ½x(1 + t), gelu_tanh from t = tanh(gelu_tanh_argument(x)).
template <class Scalar>
[[nodiscard]] inline Scalar gelu_tanh_from_tanh(Scalar x, Scalar t) noexcept {
  return Scalar(0.5) * x * (Scalar(1) + t);
}

/// Returns ½x(1 + tanh(β(x + κx³))), β = √2·(2/√π)·½ = √(2/π), κ = 0.044715 (PyTorch's constants).
template <class Scalar>
[[nodiscard]] inline Scalar gelu_tanh(Scalar x) noexcept {
  return gelu_tanh_from_tanh(x, nn::tanh(gelu_tanh_argument(x)));
}

/// gelu_tanh over x in place, in chunks: the arguments, then tanh_in_place over the chunk (the
/// vector tanh in float), then ½x(1 + t); each element's operations and bits as gelu_tanh(x).
template <class Scalar>
inline void apply_gelu_tanh(Scalar* p, std::size_t n) noexcept {
  constexpr std::size_t kChunk = 256;
  Scalar t[kChunk];
  for (std::size_t i = 0; i < n; i += kChunk) {
    const std::size_t m = n - i < kChunk ? n - i : kChunk;
    for (std::size_t j = 0; j < m; ++j) t[j] = gelu_tanh_argument(p[i + j]);
    tanh_in_place(t, m);
    for (std::size_t j = 0; j < m; ++j) p[i + j] = gelu_tanh_from_tanh(p[i + j], t[j]);
  }
}

/// Returns x·tanh(log1p(eˣ)) with one exponential instead of three transcendental calls (Diffusion
/// Policy evaluates ~50 000 per UNet pass): tanh(log(1 + u)) = ((1+u)² − 1)/((1+u)² + 1) = n/(n + 2)
/// with n = u(u + 2), u = eˣ, which has no cancellation for either sign of x. For x > 20 the tanh
/// is 1 in float and double (and n would overflow float from x ≈ 44). Finite for every finite x.
template <class Scalar>
[[nodiscard]] inline Scalar mish(Scalar x) noexcept {
  if (x > Scalar(20)) return x;
  const Scalar u = std::exp(x);
  const Scalar n = u * (u + Scalar(2));
  return x * (n / (n + Scalar(2)));
}

/// Returns x/(1 + e⁻ˣ); -0 for very negative x, never NaN for finite x.
template <class Scalar>
[[nodiscard]] inline Scalar silu(Scalar x) noexcept {
  return x / (Scalar(1) + std::exp(-x));
}

/// Returns f(x) for the activation `a`.
template <class Scalar>
[[nodiscard]] inline Scalar activate(Activation a, Scalar x) noexcept {
  switch (a) {
    case Activation::none:
      return x;
    case Activation::relu:
      return relu(x);
    case Activation::gelu_erf:
      return gelu_erf(x);
    case Activation::gelu_tanh:
      return gelu_tanh(x);
    case Activation::mish:
      return mish(x);
    case Activation::silu:
      return silu(x);
  }
  return x;
}

/// Applies `a` to every element of x in place. Never allocates.
template <class Scalar>
inline void apply_activation(Activation a, Span<Scalar> x) noexcept {
  Scalar* p = x.data();
  const std::size_t n = x.size();
  // One loop per case so each is a tight, vectorisable (relu, gelu_tanh in float) or call-only
  // (others) loop.
  switch (a) {
    case Activation::none:
      return;
    case Activation::relu:
      for (std::size_t i = 0; i < n; ++i) p[i] = relu(p[i]);
      return;
    case Activation::gelu_erf:
      for (std::size_t i = 0; i < n; ++i) p[i] = gelu_erf(p[i]);
      return;
    case Activation::gelu_tanh:
      apply_gelu_tanh(p, n);
      return;
    case Activation::mish:
      for (std::size_t i = 0; i < n; ++i) p[i] = mish(p[i]);
      return;
    case Activation::silu:
      for (std::size_t i = 0; i < n; ++i) p[i] = silu(p[i]);
      return;
  }
}

/// Elements below which apply_activation(a, x, pool) stays on the caller: a dispatch costs about
/// 1 µs, and one of these activations about 2 (gelu_tanh in float) to 20 ns per element.
inline constexpr std::size_t kParallelActivationMin = 2048;

/// apply_activation(a, x) split over the pool's threads in contiguous ranges, for the
/// activations that call libm per element (ReLU stays on the caller: one vector op per element).
/// Element-wise, so the result is the same bits on any thread count. Never allocates.
template <class Scalar>
inline void apply_activation(Activation a, Span<Scalar> x, ThreadPool* pool) noexcept {
  const std::size_t n = x.size();
  const std::size_t threads = pool ? static_cast<std::size_t>(pool->threads()) : 1;
  if (a == Activation::none || a == Activation::relu || threads < 2 || n < kParallelActivationMin) {
    apply_activation(a, x);
    return;
  }
  pool->for_each_task(threads, [&](std::size_t t) noexcept {
    const auto [lo, hi] = ThreadPool::partition(n, threads, t);
    apply_activation(a, Span<Scalar>(x.data() + lo, hi - lo));
  });
}

}  // namespace adapt3r::nn
