// SPDX-License-Identifier: MIT
// EncoderWorkspace: what one Adapt3REncoder::encode() call writes (outputs, inspectable
// intermediates, scratch) and the wall time of its stages.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>

#include "adapt3r/compute/thread_pool.hpp"
#include "adapt3r/compute/workspace.hpp"
#include "adapt3r/core/span.hpp"
#include "adapt3r/geometry/deproject.hpp"
#include "adapt3r/geometry/rigid_transform.hpp"
#include "adapt3r/sampling/farthest_point_sampler.hpp"

namespace adapt3r::encoder {

/// Wall time of encode()'s stages, in milliseconds (filled when EncoderWorkspace::time_stages).
struct EncoderTimings {
  double geometry = 0;  ///< depth decoding, deprojection + resize, crops, zeroing, hand frame
  double backbone =
      0;  ///< CLIP normalisation, stem + layer1, FPN, point-major features (all cameras)
  double sampling = 0;  ///< FPS, gather, positional encoding, per-point concatenation
  double pooling = 0;   ///< AttentionExtractor
  double tokens = 0;    ///< task token, language projection, proprioception
  [[nodiscard]] double total() const noexcept {
    return geometry + backbone + sampling + pooling + tokens;
  }
};

template <class Scalar>
class Adapt3REncoder;

/// Everything one encode() call writes: its outputs, its inspectable intermediates and its
/// scratch, all carved from one block (Adapt3REncoder::workspace_size() says how big; the block is
/// owned, the caller's, or part of a PolicyWorkspace's). Made by Adapt3REncoder::make_workspace();
/// one per thread; encode() never allocates. The spans stay valid (and keep the last call's
/// values) until the next encode().
template <class Scalar>
class EncoderWorkspace {
 public:
  using Index = std::ptrdiff_t;

  /// Outputs: the perception token z [extractor.out_channels], the proprioception token
  /// [lowdim_encoder.output_size] and the task token [lang_embed_dim].
  [[nodiscard]] Span<const Scalar> perception() const noexcept { return z_; }
  [[nodiscard]] Span<const Scalar> lowdim() const noexcept { return z_low_; }
  [[nodiscard]] Span<const Scalar> task_token() const noexcept { return task_token_; }

  /// Inspection (free: these are the buffers the stages work in).
  /// World-frame point map after the nearest resize, before zeroing: [N, 3], camera-major.
  [[nodiscard]] Span<const Scalar> points_world() const noexcept { return points_world_; }
  /// Points after zeroing and the hand-frame transform, [N, 3].
  [[nodiscard]] Span<const Scalar> points_hand() const noexcept { return points_hand_; }
  /// 1 = kept by the crops, [N].
  [[nodiscard]] Span<const std::uint8_t> mask() const noexcept { return keep_; }
  /// FPN features, point-major [N, hidden] (zeroed where masked).
  [[nodiscard]] Span<const Scalar> features() const noexcept { return features_; }
  /// The sampled point indices, [num_points].
  [[nodiscard]] Span<const std::int64_t> fps_indices() const noexcept { return fps_idx_; }
  /// The per-point inputs of the pooling, [num_points, channels].
  [[nodiscard]] Span<const Scalar> point_features() const noexcept { return point_feat_; }
  /// Softmax weights per head, [heads, num_points]; written only when record_attention is set.
  [[nodiscard]] Span<const Scalar> attention() const noexcept { return attention_; }
  /// Points kept by the crops in the last call.
  [[nodiscard]] Index kept_points() const noexcept { return kept_; }
  [[nodiscard]] const EncoderTimings& timings() const noexcept { return timings_; }
  [[nodiscard]] int threads() const noexcept { return pool_ ? pool_->threads() : 1; }
  /// The pool encode() runs on (borrowed, or owned when made by make_workspace(threads)).
  [[nodiscard]] ThreadPool* pool() const noexcept { return pool_; }
  /// Bytes of the block this workspace's buffers, scratch and FPS sampler are carved from:
  /// exactly Adapt3REncoder::workspace_size(threads).bytes().
  [[nodiscard]] std::size_t memory_bytes() const noexcept { return bytes_; }

  bool record_attention = false;  ///< copy the attention weights out (4·M values)
  bool time_stages = false;       ///< fill timings() (a clock read per stage)

 private:
  friend class Adapt3REncoder<Scalar>;

  ThreadPool* pool_ = nullptr;
  std::unique_ptr<ThreadPool> owned_pool_;  // only for an encoder run on its own
  Workspace block_;  // owned or the caller's; empty inside a PolicyWorkspace (whose block it is)
  Span<std::byte> scratch_;
  std::size_t camera_scratch_bytes_ =
      0;  // per-camera slice of scratch_ when cameras run side by side
  bool camera_parallel_ = false;
  Span<CameraSetup<Scalar>> cams_;  // the observation's poses in Scalar, set by check()
  RigidTransform<Scalar> T_hand_world_;
  Span<Scalar> depth_m_, image_, layer1_, fpn_;
  Span<Scalar> points_world_, pos_, points_hand_, features_;
  Span<std::uint8_t> keep_;
  Span<std::int64_t> fps_idx_;
  Span<Scalar> sel_pos_, nerf_, point_feat_, attention_;
  Span<bool> sel_mask_;
  Span<Scalar> task_in_, task_token_, lang_, lowdim_in_, z_, z_low_;
  sampling::FarthestPointSampler<Scalar> sampler_;
  Index kept_ = 0;
  EncoderTimings timings_;
  std::size_t bytes_ = 0;
};

}  // namespace adapt3r::encoder
