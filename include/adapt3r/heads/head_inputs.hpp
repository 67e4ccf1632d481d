// SPDX-License-Identifier: MIT
// HeadInputs: the three encoder tokens every action head consumes (heads.md §1.1).
#pragma once

namespace adapt3r::heads {

/// The encoder outputs one head call reads (batch 1, frame_stack 1). Not owned; each must stay
/// valid for the call. Widths are the head's configuration's (see each head's documentation).
template <class Scalar>
struct HeadInputs {
  const Scalar* perception;  ///< [embed_dim] z_perc, the AttentionExtractor output (no LayerNorm)
  const Scalar* lowdim;      ///< [lowdim embed dim] z_low, the lowdim encoder output
  const Scalar* task;        ///< [lang_embed_dim] task token, the task encoder output
};

}  // namespace adapt3r::heads
