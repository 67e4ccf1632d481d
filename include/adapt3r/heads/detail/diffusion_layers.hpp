// SPDX-License-Identifier: MIT
// The UNet's GEMM-shaped layers: weights packed once as the GEMM's A operand, optionally in bf16/fp16.
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#include "adapt3r/compute/gemm.hpp"
#include "adapt3r/compute/thread_pool.hpp"
#include "adapt3r/config.hpp"
#include "adapt3r/core/float16.hpp"
#include "adapt3r/core/result.hpp"
#include "adapt3r/core/span.hpp"
#include "adapt3r/nn/detail/im2col.hpp"

namespace adapt3r::heads {

/// How the UNet's large weights are stored. Arithmetic is always in Scalar (float32
/// accumulation for float): reduced formats are widened block by block inside the GEMM.
enum class WeightPrecision : std::uint8_t {
  full,      ///< Scalar, the default and the parity reference
  bfloat16,  ///< round-to-nearest-even bfloat16 (8 mantissa bits)
  float16,   ///< IEEE binary16 (11 mantissa bits; the UNet's weights are far inside its range)
};

namespace detail {

using didx = std::ptrdiff_t;

/// Returns half_bits_to_float(h) without branches, so the widening loop vectorises: the
/// exponent and mantissa bits shifted into a float and scaled by 2^112 give every finite value
/// exactly (binary16 subnormals become float subnormals first; exact unless the FPU flushes
/// subnormals); inf/NaN are selected separately. Tested against half_bits_to_float for all 2^16 inputs.
[[nodiscard]] inline float half_to_float_branchless(std::uint16_t h) noexcept {
  const std::uint32_t sign = (static_cast<std::uint32_t>(h) & 0x8000u) << 16;
  const std::uint32_t em = static_cast<std::uint32_t>(h) & 0x7fffu;
  const std::uint32_t finite = adapt3r::detail::float_bits(adapt3r::detail::bits_float(em << 13) * 0x1p112f);
  const std::uint32_t special = 0x7f800000u | ((em & 0x3ffu) << 13);
  return adapt3r::detail::bits_float((em >= 0x7c00u ? special : finite) | sign);
}

/// A GEMM A operand stored as 16-bit floats in PackedMatrix's layout, widened into the
/// scratch one MC×KC block at a time (the gemm reads that block from L2 for every column panel).
template <class Scalar, int MR, bool Brain>
struct HalfPackedOperand {
  static constexpr bool needs_scratch = true;
  static constexpr int width = MR;
  const std::uint16_t* data;
  didx x_pad;
  const Scalar* block(Scalar* scratch, didx k0, didx kc, didx x0, didx xn) const noexcept {
    const std::uint16_t* src = data + k0 * x_pad + (x0 / MR) * kc * MR;
    const didx n = (xn + MR - 1) / MR * MR * kc;
    for (didx i = 0; i < n; ++i) {
      scratch[i] = static_cast<Scalar>(Brain ? bfloat16_bits_to_float(src[i]) : half_to_float_branchless(src[i]));
    }
    return scratch;
  }
};

/// Weights W [M, K] packed once as the left GEMM operand, in full or reduced precision.
template <class Scalar>
class PackedWeights {
 public:
  using Blocking = GemmBlocking<Scalar>;

  /// Packs op(W): W[m,k] = src[m*ld + k] (Transpose::no) or src[k*ld + m] (yes).
  [[nodiscard]] static Result<PackedWeights> create(const Scalar* src, didx M, didx K, didx ld, Transpose t,
                                                    WeightPrecision precision) {
    auto p = PackedMatrix<Scalar>::pack_a(src, M, K, ld, t);
    if (!p) return p.error();
    PackedWeights w;
    w.M_ = M;
    w.K_ = K;
    w.precision_ = precision;
    if (precision == WeightPrecision::full) {
      w.full_ = std::move(p).value();
    } else {
      const didx n = (M + Blocking::MR - 1) / Blocking::MR * Blocking::MR * K;
      w.half_.resize(static_cast<std::size_t>(n));
      const Scalar* d = p.value().data();
      for (didx i = 0; i < n; ++i) {
        const auto f = static_cast<float>(d[i]);
        w.half_[static_cast<std::size_t>(i)] =
            precision == WeightPrecision::bfloat16 ? float_to_bfloat16_bits(f) : float_to_half_bits(f);
      }
    }
    return w;
  }

  [[nodiscard]] didx rows() const noexcept { return M_; }
  [[nodiscard]] didx depth() const noexcept { return K_; }
  /// Bytes the weights occupy (what one product streams from memory).
  [[nodiscard]] std::size_t bytes() const noexcept {
    const auto n = static_cast<std::size_t>((M_ + Blocking::MR - 1) / Blocking::MR * Blocking::MR * K_);
    return precision_ == WeightPrecision::full ? n * sizeof(Scalar) : n * sizeof(std::uint16_t);
  }

  /// Scratch elements run() needs for N columns on `threads` participants.
  [[nodiscard]] std::size_t scratch_size(didx N, int threads) const noexcept {
    return gemm_scratch_size<Scalar>(M_, N, K_, threads, precision_ == WeightPrecision::full, false);
  }

  /// C[M, N] = epilogue(W · B) for a B operand of the gemm's operand interface.
  template <class BOp>
  void run(didx N, const BOp& b, Scalar* C, didx ldc, const GemmEpilogue<Scalar>& epi, Span<Scalar> scratch,
           ThreadPool* pool) const noexcept {
    constexpr int MR = Blocking::MR;
    const didx x_pad = (M_ + MR - 1) / MR * MR;
    switch (precision_) {
      case WeightPrecision::full:
        adapt3r::detail::gemm_run(M_, N, K_, adapt3r::detail::prepacked<Scalar, MR>(full_), b, C, ldc, epi, scratch,
                                  pool);
        break;
      case WeightPrecision::bfloat16:
        adapt3r::detail::gemm_run(M_, N, K_, HalfPackedOperand<Scalar, MR, true>{half_.data(), x_pad}, b, C, ldc,
                                  epi, scratch, pool);
        break;
      case WeightPrecision::float16:
        adapt3r::detail::gemm_run(M_, N, K_, HalfPackedOperand<Scalar, MR, false>{half_.data(), x_pad}, b, C, ldc,
                                  epi, scratch, pool);
        break;
    }
  }

 private:
  PackedMatrix<Scalar> full_;
  std::vector<std::uint16_t> half_;
  didx M_ = 0, K_ = 0;
  WeightPrecision precision_ = WeightPrecision::full;
};

/// Conv1d over one sequence x [Cin, T] (PyTorch semantics, zero padding) as W [Cout, Cin·k] ·
/// implicit im2col; the bias is the GEMM's row bias; `accumulate` adds onto y (a residual).
template <class Scalar>
class DiffusionConv1d {
 public:
  [[nodiscard]] static Result<DiffusionConv1d> create(const std::vector<Scalar>& weight, std::vector<Scalar> bias,
                                                      didx cin, didx cout, didx kernel, didx stride, didx pad,
                                                      WeightPrecision precision) {
    auto w = PackedWeights<Scalar>::create(weight.data(), cout, cin * kernel, cin * kernel, Transpose::no, precision);
    if (!w) return w.error();
    DiffusionConv1d c;
    c.w_ = std::move(w).value();
    c.bias_ = std::move(bias);
    c.cin_ = cin;
    c.cout_ = cout;
    c.k_ = kernel;
    c.stride_ = stride;
    c.pad_ = pad;
    return c;
  }

  [[nodiscard]] didx out_length(didx T) const noexcept { return (T + 2 * pad_ - k_) / stride_ + 1; }
  [[nodiscard]] didx out_channels() const noexcept { return cout_; }
  [[nodiscard]] std::size_t scratch_size(didx T, int threads) const noexcept {
    return w_.scratch_size(out_length(T), threads);
  }
  [[nodiscard]] std::size_t weight_bytes() const noexcept { return w_.bytes() + bias_.size() * sizeof(Scalar); }
  [[nodiscard]] double macs(didx T) const noexcept {
    return static_cast<double>(cout_) * static_cast<double>(cin_ * k_) * static_cast<double>(out_length(T));
  }

  /// y [Cout, T_out] = conv(x [Cin, T]) + bias (+ y when accumulate). @pre y does not alias x.
  void forward(const Scalar* x, didx T, Scalar* y, Span<Scalar> scratch, ThreadPool* pool,
               bool accumulate = false) const noexcept {
    const didx To = out_length(T);
    GemmEpilogue<Scalar> epi;
    epi.accumulate = accumulate;
    epi.row_bias = bias_.data();
    adapt3r::detail::with_panel_width<Scalar>(To, [&](auto width) {
      constexpr int R = decltype(width)::value;
      const nn::detail::Im2colOperand<Scalar, R> b{x, 1, T, 1, k_, 1, stride_, 0, pad_, 1, 1, 1, To};
      w_.run(To, b, y, To, epi, scratch, pool);
    });
  }

 private:
  PackedWeights<Scalar> w_;
  std::vector<Scalar> bias_;
  didx cin_ = 0, cout_ = 0, k_ = 1, stride_ = 1, pad_ = 0;
};

/// ConvTranspose1d [Cin, Cout, k], stride s, padding p (DP's Upsample1d: k 4, s 2, p 1): one GEMM
/// into a [Cout·k, T] column buffer, then a scatter over (o, k, t) in a fixed order.
template <class Scalar>
class DiffusionConvTranspose1d {
 public:
  [[nodiscard]] static Result<DiffusionConvTranspose1d> create(const std::vector<Scalar>& weight,
                                                               std::vector<Scalar> bias, didx cin, didx cout,
                                                               didx kernel, didx stride, didx pad,
                                                               WeightPrecision precision) {
    // A[(o, k), i] = w[i, o, k]: the stored [Cin, Cout·k] matrix, transposed.
    auto w = PackedWeights<Scalar>::create(weight.data(), cout * kernel, cin, cout * kernel, Transpose::yes,
                                           precision);
    if (!w) return w.error();
    DiffusionConvTranspose1d c;
    c.w_ = std::move(w).value();
    c.bias_ = std::move(bias);
    c.cin_ = cin;
    c.cout_ = cout;
    c.k_ = kernel;
    c.stride_ = stride;
    c.pad_ = pad;
    return c;
  }

  [[nodiscard]] didx out_length(didx T) const noexcept { return (T - 1) * stride_ - 2 * pad_ + k_; }
  /// Scratch elements: the column buffer plus the GEMM's.
  [[nodiscard]] std::size_t scratch_size(didx T, int threads) const noexcept {
    return cols_size(T) + w_.scratch_size(T, threads);
  }
  [[nodiscard]] std::size_t weight_bytes() const noexcept { return w_.bytes() + bias_.size() * sizeof(Scalar); }
  [[nodiscard]] double macs(didx T) const noexcept {
    return static_cast<double>(cout_ * k_) * static_cast<double>(cin_) * static_cast<double>(T);
  }

  /// y [Cout, T_out] = convtranspose(x [Cin, T]) + bias. @pre y does not alias x.
  void forward(const Scalar* x, didx T, Scalar* y, Span<Scalar> scratch, ThreadPool* pool) const noexcept {
    const didx To = out_length(T);
    Scalar* cols = scratch.data();
    const Span<Scalar> gemm_scratch = scratch.subspan(cols_size(T), scratch.size() - cols_size(T));
    const GemmEpilogue<Scalar> epi;
    adapt3r::detail::with_panel_width<Scalar>(T, [&](auto width) {
      constexpr int R = decltype(width)::value;
      const adapt3r::detail::StridedOperand<Scalar, R> b{x, 1, T, T};
      w_.run(T, b, cols, T, epi, gemm_scratch, pool);
    });
    for (didx o = 0; o < cout_; ++o) {
      Scalar* yo = y + o * To;
      for (didx t = 0; t < To; ++t) yo[t] = bias_[static_cast<std::size_t>(o)];
      for (didx kk = 0; kk < k_; ++kk) {
        const Scalar* c = cols + (o * k_ + kk) * T;
        for (didx t = 0; t < T; ++t) {
          const didx to = t * stride_ + kk - pad_;
          if (to >= 0 && to < To) yo[to] += c[t];
        }
      }
    }
  }

 private:
  [[nodiscard]] std::size_t cols_size(didx T) const noexcept {
    return align_workspace(static_cast<std::size_t>(cout_ * k_ * T) * sizeof(Scalar)) / sizeof(Scalar);
  }

  PackedWeights<Scalar> w_;
  std::vector<Scalar> bias_;
  didx cin_ = 0, cout_ = 0, k_ = 1, stride_ = 1, pad_ = 0;
};

}  // namespace detail
}  // namespace adapt3r::heads
