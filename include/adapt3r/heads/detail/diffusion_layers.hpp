// SPDX-License-Identifier: MIT
// The UNet's GEMM-shaped layers: weights packed once as the GEMM's A operand, optionally in bf16/fp16.
#pragma once

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#include "adapt3r/compute/gemm.hpp"
#include "adapt3r/compute/streamed_gemm.hpp"
#include "adapt3r/compute/thread_pool.hpp"
#include "adapt3r/compute/workspace.hpp"
#include "adapt3r/config.hpp"
#include "adapt3r/core/float16.hpp"
#include "adapt3r/core/index.hpp"
#include "adapt3r/core/result.hpp"
#include "adapt3r/core/span.hpp"
#include "adapt3r/heads/head_inputs.hpp"

namespace adapt3r::heads {

namespace detail {

using didx = std::ptrdiff_t;

[[nodiscard]] constexpr StreamedFormat streamed_format(WeightPrecision p) noexcept {
  return p == WeightPrecision::bfloat16  ? StreamedFormat::bfloat16
         : p == WeightPrecision::float16 ? StreamedFormat::float16
                                         : StreamedFormat::full;
}

/// Weights W [M, K] packed once for the weight-streaming GEMM (compute/streamed_gemm.hpp), with
/// B packed k-major into the caller's scratch by each layer.
template <class Scalar>
class PackedWeights {
 public:
  /// Packs op(W): W[m,k] = src[m*ld + k] (Transpose::no) or src[k*ld + m] (yes).
  [[nodiscard]] static Result<PackedWeights> create(const Scalar* src, didx M, didx K, didx ld,
                                                    Transpose t, WeightPrecision precision) {
    ADAPT3R_TRY(auto m,
                StreamedMatrix<Scalar>::create(src, M, K, ld, t, streamed_format(precision)));
    PackedWeights w;
    w.m_ = std::move(m);
    return w;
  }

  [[nodiscard]] didx rows() const noexcept { return m_.rows(); }
  [[nodiscard]] didx depth() const noexcept { return m_.depth(); }
  /// Bytes the weights occupy (what one product streams from memory).
  [[nodiscard]] std::size_t bytes() const noexcept { return m_.bytes(); }
  /// Row stride of the packed B for N columns.
  [[nodiscard]] static didx ldb(didx N) noexcept {
    return StreamedMatrix<Scalar>::padded_columns(N);
  }
  /// Scratch elements of the packed B [K, ldb(N)].
  [[nodiscard]] std::size_t scratch_count(didx N) const noexcept {
    return align_workspace(to_size(m_.depth() * ldb(N)) * sizeof(Scalar)) / sizeof(Scalar);
  }

  /// C[M, N] = epilogue(W · B) for B packed k-major with row stride ldb(N) (padding zeroed).
  void run(didx N, const Scalar* b, Scalar* C, didx ldc, const GemmEpilogue<Scalar>& epi,
           ThreadPool* pool) const noexcept {
    m_.run(N, b, ldb(N), C, ldc, epi, pool);
  }

 private:
  StreamedMatrix<Scalar> m_;
};

/// What both convolutions hold: packed weights, bias and geometry.
template <class Scalar>
class DiffusionConvBase {
 public:
  [[nodiscard]] std::size_t weight_bytes() const noexcept {
    return w_.bytes() + bias_.size() * sizeof(Scalar);
  }
  [[nodiscard]] didx in_channels() const noexcept { return cin_; }
  [[nodiscard]] didx out_channels() const noexcept { return cout_; }

 protected:
  /// The GEMM's B for x [rows, T] itself: x where its rows already are ld apart, else x copied
  /// into b with rows ld apart (padding columns zero).
  static const Scalar* rows_at_ld(const Scalar* x, didx rows, didx T, didx ld, Scalar* b) noexcept {
    if (ld == T) return x;
    for (didx i = 0; i < rows; ++i)
      for (didx t = 0; t < ld; ++t) b[i * ld + t] = t < T ? x[i * T + t] : Scalar(0);
    return b;
  }

  [[nodiscard]] VoidResult init(Result<PackedWeights<Scalar>> w, std::vector<Scalar> bias, didx cin,
                                didx cout, didx kernel, didx stride, didx pad) {
    ADAPT3R_TRY(w_, std::move(w));
    bias_ = std::move(bias);
    cin_ = cin;
    cout_ = cout;
    k_ = kernel;
    stride_ = stride;
    pad_ = pad;
    return Ok{};
  }

  PackedWeights<Scalar> w_;
  std::vector<Scalar> bias_;
  didx cin_ = 0, cout_ = 0, k_ = 1, stride_ = 1, pad_ = 0;
};

/// Conv1d over one sequence x [Cin, T] (PyTorch semantics, zero padding) as W [Cout, Cin·k] ·
/// implicit im2col; the bias is the GEMM's row bias; `accumulate` adds onto y (a residual).
template <class Scalar>
class DiffusionConv1d : public DiffusionConvBase<Scalar> {
  using Base = DiffusionConvBase<Scalar>;
  using Base::w_, Base::bias_, Base::cin_, Base::cout_, Base::k_, Base::stride_, Base::pad_;

 public:
  [[nodiscard]] static Result<DiffusionConv1d> create(const std::vector<Scalar>& weight,
                                                      std::vector<Scalar> bias, didx cin, didx cout,
                                                      didx kernel, didx stride, didx pad,
                                                      WeightPrecision precision) {
    DiffusionConv1d c;
    ADAPT3R_RETURN_IF_ERROR(
        c.init(PackedWeights<Scalar>::create(weight.data(), cout, cin * kernel, cin * kernel,
                                             Transpose::no, precision),
               std::move(bias), cin, cout, kernel, stride, pad));
    return c;
  }

  [[nodiscard]] didx out_length(didx T) const noexcept { return (T + 2 * pad_ - k_) / stride_ + 1; }
  [[nodiscard]] std::size_t scratch_count(didx T, int /*threads*/) const noexcept {
    return w_.scratch_count(out_length(T));
  }
  [[nodiscard]] double macs(didx T) const noexcept {
    return static_cast<double>(cout_) * static_cast<double>(cin_ * k_) *
           static_cast<double>(out_length(T));
  }

  /// y [Cout, T_out] = conv(x [Cin, T]) + bias (+ y when accumulate). @pre y does not alias x;
  /// T >= 1 (the UNet's lengths are: its config requires horizon >= 1, a multiple of 2^(levels-1)).
  void forward(const Scalar* x, didx T, Scalar* y, Span<Scalar> scratch, ThreadPool* pool,
               bool accumulate = false) const noexcept {
    ADAPT3R_ASSERT(T >= 1, "DiffusionConv1d::forward: T must be at least 1 (im2col reads x[0..T))");
    const didx To = out_length(T), ld = PackedWeights<Scalar>::ldb(To);
    GemmEpilogue<Scalar> epi;
    epi.accumulate = accumulate;
    epi.row_bias = bias_.data();
    Scalar* b = scratch.data();
    // A 1×1 convolution is the GEMM of x itself (no copy where T is already a padded width).
    if (k_ == 1 && stride_ == 1 && pad_ == 0) {
      w_.run(To, Base::rows_at_ld(x, cin_, T, ld, b), y, To, epi, pool);
      return;
    }
    const auto rows = [&](std::size_t c0, std::size_t c1) {
      im2col(x, T, To, ld, static_cast<didx>(c0), static_cast<didx>(c1), b);
    };
    if (pool != nullptr && pool->threads() > 1 && to_size(cin_ * k_ * ld) >= kParallelIm2colMin)
      pool->parallel_for(to_size(cin_), rows);
    else
      rows(0, to_size(cin_));
    w_.run(To, b, y, To, epi, pool);
  }

 private:
  /// Elements of B below which im2col stays on the caller (a dispatch costs about 1 µs).
  static constexpr std::size_t kParallelIm2colMin = 8192;
  /// The widest padding im2col_same handles (kernels up to 9).
  static constexpr didx kMaxSamePad = 4;

  /// im2col dispatch: the UNet's "same" convolutions (stride 1, 2·pad = k − 1, so T_out = T) at
  /// lengths where ld == T take im2col_same; the rest (strided, other paddings) the general rows.
  void im2col(const Scalar* x, didx T, didx To, didx ld, didx c0, didx c1,
              Scalar* b) const noexcept {
    if (stride_ == 1 && 2 * pad_ == k_ - 1 && pad_ <= kMaxSamePad && ld == T) {
      switch (T) {
        case 1:
          return im2col_same<1>(x, c0, c1, b);
        case 2:
          return im2col_same<2>(x, c0, c1, b);
        case 4:
          return im2col_same<4>(x, c0, c1, b);
        case 8:
          return im2col_same<8>(x, c0, c1, b);
        case 16:
          return im2col_same<16>(x, c0, c1, b);
        default:
          break;
      }
    }
    im2col_rows(x, T, To, ld, c0, c1, b);
  }

  /// im2col_rows for a "same" convolution over N = T = ld values: channel ci's k rows are the k
  /// windows line[kk, kk + N) of x[ci] with pad zeros on each side, written as fixed-length copies
  /// (at N = 2 a row is two values, and a loop per row cost more than the values).
  template <int N>
  void im2col_same(const Scalar* x, didx c0, didx c1, Scalar* b) const noexcept {
    Scalar line[N + 2 * kMaxSamePad] = {};
    const didx k = k_, pad = pad_;
    for (didx ci = c0; ci < c1; ++ci) {
      const Scalar* ADAPT3R_RESTRICT xc = x + ci * N;
      for (int t = 0; t < N; ++t) line[pad + t] = xc[t];
      Scalar* ADAPT3R_RESTRICT rows = b + ci * k * N;
      for (didx kk = 0; kk < k; ++kk) {
        for (int t = 0; t < N; ++t) rows[kk * N + t] = line[kk + t];
      }
    }
  }

  /// im2col of input channels [c0, c1), k-major: B[ci·k + kk][t] = x[ci, t·stride + kk − pad] for
  /// t < To, zero outside x, in the padding and in the columns [To, ld).
  void im2col_rows(const Scalar* x, didx T, didx To, didx ld, didx c0, didx c1,
                   Scalar* b) const noexcept {
    for (didx ci = c0; ci < c1; ++ci) {
      const Scalar* ADAPT3R_RESTRICT xc = x + ci * T;
      for (didx kk = 0; kk < k_; ++kk) {
        Scalar* ADAPT3R_RESTRICT row = b + (ci * k_ + kk) * ld;
        // Rows are a few values long: a clamped read and a select, branch-free, rather than a
        // test and a load per element (or short loops, which GCC turns into memset calls).
        for (didx t = 0; t < ld; ++t) {
          const didx s = t * stride_ + kk - pad_;
          const Scalar v = xc[std::min(std::max(s, didx(0)), T - 1)];
          row[t] = t < To && s >= 0 && s < T ? v : Scalar(0);
        }
      }
    }
  }
};

/// ConvTranspose1d [Cin, Cout, k], stride s, padding p (DP's Upsample1d: k 4, s 2, p 1): one GEMM
/// into a [Cout·k, T] column buffer, then a scatter over (o, k, t) in a fixed order.
template <class Scalar>
class DiffusionConvTranspose1d : public DiffusionConvBase<Scalar> {
  using Base = DiffusionConvBase<Scalar>;
  using Base::w_, Base::bias_, Base::cin_, Base::cout_, Base::k_, Base::stride_, Base::pad_;

 public:
  [[nodiscard]] static Result<DiffusionConvTranspose1d> create(const std::vector<Scalar>& weight,
                                                               std::vector<Scalar> bias, didx cin,
                                                               didx cout, didx kernel, didx stride,
                                                               didx pad,
                                                               WeightPrecision precision) {
    // A[(o, k), i] = w[i, o, k]: the stored [Cin, Cout·k] matrix, transposed.
    DiffusionConvTranspose1d c;
    ADAPT3R_RETURN_IF_ERROR(
        c.init(PackedWeights<Scalar>::create(weight.data(), cout * kernel, cin, cout * kernel,
                                             Transpose::yes, precision),
               std::move(bias), cin, cout, kernel, stride, pad));
    return c;
  }

  [[nodiscard]] didx out_length(didx T) const noexcept { return (T - 1) * stride_ - 2 * pad_ + k_; }
  /// Scratch elements: the column buffer plus the GEMM's.
  [[nodiscard]] std::size_t scratch_count(didx T, int /*threads*/) const noexcept {
    return cols_size(T) + w_.scratch_count(T);
  }
  [[nodiscard]] double macs(didx T) const noexcept {
    return static_cast<double>(cout_ * k_) * static_cast<double>(cin_) * static_cast<double>(T);
  }

  /// y [Cout, T_out] = convtranspose(x [Cin, T]) + bias. @pre y does not alias x.
  void forward(const Scalar* x, didx T, Scalar* y, Span<Scalar> scratch,
               ThreadPool* pool) const noexcept {
    const didx To = out_length(T);
    Scalar* cols = scratch.data();
    Scalar* b = scratch.data() + cols_size(T);
    const didx ld = PackedWeights<Scalar>::ldb(T);
    const GemmEpilogue<Scalar> epi;
    w_.run(T, Base::rows_at_ld(x, cin_, T, ld, b), cols, T, epi, pool);
    for (didx o = 0; o < cout_; ++o) {
      Scalar* yo = y + o * To;
      for (didx t = 0; t < To; ++t) yo[t] = bias_[to_size(o)];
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
    return align_workspace(to_size(cout_ * k_ * T) * sizeof(Scalar)) / sizeof(Scalar);
  }
};

}  // namespace detail
}  // namespace adapt3r::heads
