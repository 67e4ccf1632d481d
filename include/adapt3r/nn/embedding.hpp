// SPDX-License-Identifier: MIT
// Embedding: rows of a learned table selected by index (torch.nn.Embedding, forward only).
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#include "adapt3r/config.hpp"
#include "adapt3r/core/index.hpp"
#include "adapt3r/core/result.hpp"
#include "adapt3r/core/span.hpp"
#include "adapt3r/core/status.hpp"

namespace adapt3r::nn {

/// A [num_embeddings, dim] table; forward copies row idx[i] to out row i (exact).
template <class Scalar>
class Embedding {
 public:
  Embedding() = default;

  /// Copies the row-major table weight [num_embeddings, dim].
  [[nodiscard]] static Result<Embedding> create(Span<const Scalar> weight,
                                                std::ptrdiff_t num_embeddings, std::ptrdiff_t dim) {
    if (num_embeddings < 0 || dim < 0 || weight.size() != to_size(num_embeddings * dim)) {
      return make_error(ErrorCode::shape_mismatch,
                        "nn::Embedding: weight has " + std::to_string(weight.size()) +
                            " values, expected " + std::to_string(num_embeddings) + " x " +
                            std::to_string(dim));
    }
    Embedding e;
    e.table_.assign(weight.begin(), weight.end());
    e.num_ = num_embeddings;
    e.dim_ = dim;
    return e;
  }

  [[nodiscard]] std::ptrdiff_t num_embeddings() const noexcept { return num_; }
  [[nodiscard]] std::ptrdiff_t dim() const noexcept { return dim_; }

  /// Writes out[i, :] = weight[idx[i], :]. An index outside [0, num_embeddings) gives a zero row
  /// and Status::index_out_of_range (PyTorch raises); the other rows are still written.
  /// @pre out.size() == idx.size() * dim(). Never allocates.
  [[nodiscard]] Status forward(Span<const std::int64_t> idx, Span<Scalar> out) const noexcept {
    ADAPT3R_ASSERT(out.size() == idx.size() * to_size(dim_),
                   "nn::Embedding::forward: out size is not idx.size() * dim");
    Status status = Status::ok;
    const auto d = to_size(dim_);
    for (std::size_t i = 0; i < idx.size(); ++i) {
      Scalar* o = out.data() + i * d;
      if (idx[i] < 0 || idx[i] >= num_) {
        for (std::size_t j = 0; j < d; ++j) o[j] = Scalar(0);
        status = Status::index_out_of_range;
        continue;
      }
      if (d) std::memcpy(o, table_.data() + to_size(idx[i]) * d, d * sizeof(Scalar));
    }
    return status;
  }

 private:
  std::vector<Scalar> table_;
  std::ptrdiff_t num_ = 0;
  std::ptrdiff_t dim_ = 0;
};

}  // namespace adapt3r::nn
