// SPDX-License-Identifier: MIT
// Linear: y = x·Wᵀ + b for a PyTorch weight W [out, in], packed once for the GEMM at load.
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

namespace adapt3r::nn {

/// A fully connected layer, torch.nn.Linear semantics, applied to the rows of x [rows, in].
/// Thread-safety: forward is const and may run concurrently with distinct scratch buffers.
template <class Scalar>
class Linear {
 public:
  Linear() = default;

  /// Packs weight [out, in] (row-major, as in a state_dict) and copies bias [out] (may be empty).
  [[nodiscard]] static Result<Linear> create(Span<const Scalar> weight, Span<const Scalar> bias,
                                             std::ptrdiff_t in_features,
                                             std::ptrdiff_t out_features) {
    if (in_features <= 0 || out_features <= 0 ||
        weight.size() != to_size(in_features * out_features)) {
      return make_error(ErrorCode::shape_mismatch,
                        "nn::Linear: weight has " + std::to_string(weight.size()) +
                            " values, expected [" + std::to_string(out_features) + ", " +
                            std::to_string(in_features) + "]");
    }
    if (!bias.empty() && bias.size() != to_size(out_features)) {
      return make_error(ErrorCode::shape_mismatch,
                        "nn::Linear: bias has " + std::to_string(bias.size()) +
                            " values, expected " + std::to_string(out_features));
    }
    ADAPT3R_TRY(auto packed, PackedMatrix<Scalar>::pack_b(weight.data(), in_features, out_features,
                                                          in_features, Transpose::yes));
    Linear l;
    l.weight_ = std::move(packed);
    l.bias_.assign(bias.begin(), bias.end());
    l.in_ = in_features;
    l.out_ = out_features;
    return l;
  }

  [[nodiscard]] std::ptrdiff_t in_features() const noexcept { return in_; }
  [[nodiscard]] std::ptrdiff_t out_features() const noexcept { return out_; }

  /// Returns the scratch elements forward() needs for `rows` rows on `threads` participants.
  [[nodiscard]] std::size_t scratch_count(std::ptrdiff_t rows, int threads) const noexcept {
    return gemm_scratch_count<Scalar>(rows, out_, in_, threads, false, true);
  }

  /// y[rows, out] = act(x[rows, in]·Wᵀ + b (+ y if accumulate)). ReLU is fused into the GEMM;
  /// other activations run as a second pass. x rows are `ldx` apart (default: in_features).
  /// @pre y does not alias x; scratch.size() >= scratch_count(rows, threads). No allocation.
  void forward(const Scalar* x, std::ptrdiff_t rows, Scalar* y, Span<Scalar> scratch,
               ThreadPool* pool = nullptr, Activation act = Activation::none,
               bool accumulate = false, std::ptrdiff_t ldx = 0) const noexcept {
    GemmEpilogue<Scalar> epi;
    epi.accumulate = accumulate;
    epi.col_bias = bias_.empty() ? nullptr : bias_.data();
    epi.activation = act == Activation::relu ? GemmActivation::relu : GemmActivation::none;
    gemm<Scalar>(rows, x, ldx > 0 ? ldx : in_, Transpose::no, weight_, y, out_, epi, scratch, pool);
    if (act != Activation::none && act != Activation::relu) {
      apply_activation(act, Span<Scalar>(y, to_size(rows * out_)), pool);
    }
  }

 private:
  PackedMatrix<Scalar> weight_;
  std::vector<Scalar> bias_;
  std::ptrdiff_t in_ = 0, out_ = 0;
};

}  // namespace adapt3r::nn
