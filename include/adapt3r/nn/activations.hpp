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

namespace detail {
/// Elements per chunk of chunked_in_place (its stack buffer: 1 KiB in float).
inline constexpr std::size_t kActivationChunk = 256;

/// p[i] = finish(p[i], t[i]) for i < n, chunk by chunk, where fill(p + i, t, m) first writes the
/// chunk's m intermediates t: the transcendental part runs as a loop of its own (a vector routine
/// or a run of calls) and the rest stays vectorisable. Each element's operations as the scalar form.
template <class Scalar, class Fill, class Finish>
inline void chunked_in_place(Scalar* p, std::size_t n, const Fill& fill,
                             const Finish& finish) noexcept {
  Scalar t[kActivationChunk];
  for (std::size_t i = 0; i < n; i += kActivationChunk) {
    const std::size_t m = n - i < kActivationChunk ? n - i : kActivationChunk;
    fill(p + i, t, m);
    for (std::size_t j = 0; j < m; ++j) p[i + j] = finish(p[i + j], t[j]);
  }
}
}  // namespace detail

/// gelu_tanh over x in place: the arguments and tanh_in_place (the vector tanh in float) per chunk,
/// then ½x(1 + t); each element's operations and bits as gelu_tanh(x).
template <class Scalar>
inline void apply_gelu_tanh(Scalar* p, std::size_t n) noexcept {
  detail::chunked_in_place(
      p, n,
      [](const Scalar* x, Scalar* t, std::size_t m) {
        for (std::size_t j = 0; j < m; ++j) t[j] = gelu_tanh_argument(x[j]);
        tanh_in_place(t, m);
      },
      [](Scalar x, Scalar t) { return gelu_tanh_from_tanh(x, t); });
}

/// Returns x·tanh(log1p(eˣ)) from x and u = eˣ: one exponential instead of three transcendental
/// calls (Diffusion Policy evaluates ~50 000 per UNet pass): tanh(log(1 + u)) = ((1+u)² − 1)/((1+u)²
/// + 1) = n/(n + 2) with n = u(u + 2), which has no cancellation for either sign of x. For x > 20
/// the tanh is 1 in float and double (and n would overflow float from x ≈ 44). Finite for every
/// finite x.
template <class Scalar>
[[nodiscard]] inline Scalar mish_from_exp(Scalar x, Scalar u) noexcept {
  const Scalar n = u * (u + Scalar(2));
  const Scalar m = x * (n / (n + Scalar(2)));
  return x > Scalar(20) ? x : m;
}

/// mish(x) = mish_from_exp(x, eˣ): see above.
template <class Scalar>
[[nodiscard]] inline Scalar mish(Scalar x) noexcept {
  return x > Scalar(20) ? x : mish_from_exp(x, std::exp(x));
}

/// p[i] = mish(p[i]) for i < n, bit for bit, with each chunk's exponentials taken first: a call
/// clobbers every vector register, so Mish's arithmetic beside it ran scalar between spills (the
/// Diffusion Policy UNet's GroupNorm + Mish, ~10 % of its bf16 loop, was mostly that).
template <class Scalar>
inline void mish_in_place(Scalar* p, std::size_t n) noexcept {
  detail::chunked_in_place(
      p, n,
      [](const Scalar* x, Scalar* u, std::size_t m) {
        for (std::size_t j = 0; j < m; ++j) u[j] = std::exp(x[j]);
      },
      [](Scalar x, Scalar u) { return mish_from_exp(x, u); });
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
      mish_in_place(p, n);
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
