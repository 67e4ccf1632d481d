// SPDX-License-Identifier: MIT
// HeadInputs: the encoder tokens every action head consumes (heads.md §1.1), the load options,
// and the one interface the heads share.
#pragma once

#include <cstdint>

#include "adapt3r/core/span.hpp"

namespace adapt3r::heads {

/// The encoder outputs one head call reads (batch 1, frame_stack 1). Not owned; each must stay
/// valid for the call. Widths are the head's perception_dim(), lowdim_dim() and task_dim().
///
/// Every head (ActHead, BakuHead, DiffusionPolicyHead) has the same interface, which the policy
/// dispatches on (docs/heads.md, "How to add a head"):
///
///     static constexpr const char* kType;   // its `head.type` in adapt3r.config
///     static Result<Head> load(WeightStore&, const ConfigReader& head, const HeadLoadOptions& = {});
///     Index chunk_size(), action_dim(), perception_dim(), lowdim_dim(), task_dim();
///     double flops();                       // one forward()
///     WorkspaceSize workspace_size(int threads);
///     Status forward(const HeadInputs&, Scalar* actions, Span<std::byte> workspace, ThreadPool*);
template <class Scalar>
struct HeadInputs {
  const Scalar*
      perception;        ///< [perception_dim] z_perc, the AttentionExtractor output (no LayerNorm)
  const Scalar* lowdim;  ///< [lowdim_dim] z_low, the lowdim encoder output
  const Scalar* task;    ///< [task_dim] task token, the task encoder output
  /// Diffusion Policy: the initial sample x_T [chunk_size·action_dim] (standard normal); the
  /// other heads ignore it.
  Span<const Scalar> noise{};
};

/// How the Diffusion Policy UNet's large weights are stored. Arithmetic is always in Scalar
/// (float32 accumulation for float): reduced formats are widened in registers as they are loaded.
enum class WeightPrecision : std::uint8_t {
  full,      ///< Scalar, the default and the parity reference
  bfloat16,  ///< round-to-nearest-even bfloat16 (8 mantissa bits)
  float16,   ///< IEEE binary16 (11 mantissa bits; the UNet's weights are far inside its range)
};

/// Load-time choices a model file does not fix; each head reads the ones that concern it.
struct HeadLoadOptions {
  /// Diffusion Policy: storage of the UNet's convolution and FiLM weights (obs_proj and the step
  /// encoder stay in Scalar). Reduced formats are opt-in; `full` is the parity reference.
  WeightPrecision weights = WeightPrecision::full;
};

}  // namespace adapt3r::heads
