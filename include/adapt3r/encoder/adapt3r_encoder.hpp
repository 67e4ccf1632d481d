// SPDX-License-Identifier: MIT
// Adapt3REncoder: one observation (RGB-D frames of calibrated cameras, hand pose, proprioception,
// task) → the three tokens the action heads consume (perception z, proprioception, task), as the
// authors' Adapt3REncoder computes them at inference (encoder.md §18), configured entirely from a
// model file's `adapt3r.config`.
#pragma once

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "adapt3r/backbone/feature_pyramid.hpp"
#include "adapt3r/backbone/input_normalization.hpp"
#include "adapt3r/backbone/resnet_layer1.hpp"
#include "adapt3r/camera/depth.hpp"
#include "adapt3r/camera/division.hpp"
#include "adapt3r/compute/thread_pool.hpp"
#include "adapt3r/compute/workspace.hpp"
#include "adapt3r/core/finite.hpp"
#include "adapt3r/core/index.hpp"
#include "adapt3r/core/result.hpp"
#include "adapt3r/core/span.hpp"
#include "adapt3r/core/status.hpp"
#include "adapt3r/encoder/attention_extractor.hpp"
#include "adapt3r/encoder/encoder_config.hpp"
#include "adapt3r/encoder/encoder_workspace.hpp"
#include "adapt3r/encoder/lang_proj.hpp"
#include "adapt3r/encoder/mlp_proj.hpp"
#include "adapt3r/encoder/point_rgb.hpp"
#include "adapt3r/encoder/proprio_normalizer.hpp"
#include "adapt3r/encoder/task_encoder.hpp"
#include "adapt3r/geometry/crop.hpp"
#include "adapt3r/geometry/deproject.hpp"
#include "adapt3r/geometry/fourier.hpp"
#include "adapt3r/geometry/rigid_transform.hpp"
#include "adapt3r/model/config_reader.hpp"
#include "adapt3r/model/weight_store.hpp"
#include "adapt3r/nn/feature_layout.hpp"
#include "adapt3r/observation/observation.hpp"
#include "adapt3r/sampling/farthest_point_sampler.hpp"

namespace adapt3r::encoder {

/// The Adapt3R encoder at inference (encoder.md §18, with the corrections at its top):
///
///     per camera c:  image = normalise(rgb8 / 255);  F_c = FPN(layer1(stem(image)))   [D, H/4, W/4]
///                    (CLIP or torchvision stem and normalisation: backbone/resnet_layer1.hpp)
///                    P_c   = world point map of the top-left pixel of every 4×4 block (fp16 path
///                            for the authors' checkpoints)
///     camera-major concatenation → N points;  mask = world box (row task_id) ∧ hand box, strict
///     P, F ← P·mask, F·mask (zeroed, not removed);  P_hand = T_hand_world · P (pinned order)
///     idx  = FPS(F[:, :30] | P_hand | all, M, start 0, DGL tie rule)   (or injected indices)
///     X[m] = [NeRF(P_hand[idx_m]), F[idx_m], lang_proj(task token)(, rgb[idx_m]·mask with do_rgb)]
///     z    = AttentionExtractor(X, mask[idx])
///     proprio token = MLPProj(normalise(proprio keys, config order));  task token = task_encoder(task)
///
/// Users with their own 2D backbone put its FPN-level maps in the observation's `features`
/// [n_cam, D, H/4, W/4]; the 2D backbone is then skipped. Injected `fps_indices` replace FPS.
///
/// Thread-safety: immutable after load(); encode() is const, one EncoderWorkspace per thread.
template <class Scalar>
class Adapt3REncoder {
 public:
  using Index = std::ptrdiff_t;

  Adapt3REncoder() = default;

  /// Builds the encoder from `ws.config()` and loads its tensors (`encoder.*`, the proprio keys'
  /// `normalizer.<key>.*`).
  /// Errors name the field or the tensor with expected and actual shape. Does not call
  /// ws.check_all_used() (the head's tensors are loaded by the head).
  [[nodiscard]] static Result<Adapt3REncoder> load(model::WeightStore& ws,
                                                   const EncoderOptions& options = {}) {
    ADAPT3R_TRY(auto cfg, EncoderConfig::read(ws.config()));
    Adapt3REncoder e;
    e.cfg_ = std::move(cfg);
    e.opt_ = options;
    if (options.fp16 != EncoderOptions::Fp16::from_model)
      e.cfg_.fp16 = options.fp16 == EncoderOptions::Fp16::on;
    const EncoderConfig& c = e.cfg_;
    const auto u = [](Index v) { return static_cast<std::uint64_t>(v); };

    ADAPT3R_TRY(e.task_, TaskEncoder<Scalar>::load(ws, c.task));
    ADAPT3R_TRY(e.lowdim_, MLPProj<Scalar>::load(ws, c.lowdim_encoder));
    ADAPT3R_TRY(e.boxes_, ws.load_vector<Scalar>("encoder.boundaries", {u(c.boundary_rows), 2, 3}));
    ADAPT3R_TRY(auto hand, ws.load_vector<Scalar>("encoder.hand_frame_boundaries", {2, 3}));
    e.hand_box_.lo = Eigen::Matrix<Scalar, 3, 1>(hand[0], hand[1], hand[2]);
    e.hand_box_.hi = Eigen::Matrix<Scalar, 3, 1>(hand[3], hand[4], hand[5]);
    // The crops keep lo < p < hi: a box that is not finite or has lo >= hi on an axis keeps no point
    // on any input, so an enabled crop with one is refused rather than masking every cloud.
    const auto check_box = [](const char* tensor, const Scalar* b, Index row) -> VoidResult {
      for (int k = 0; k < 3; ++k)
        if (!(std::isfinite(b[k]) && std::isfinite(b[3 + k]) && b[k] < b[3 + k]))
          return make_error(ErrorCode::invalid_config,
                            std::string("tensor '") + tensor + "' row " + std::to_string(row) +
                                ", axis " + std::to_string(k) + ": lo = " + exact_text(b[k]) +
                                ", hi = " + exact_text(b[3 + k]) +
                                " (a crop box needs finite lo < hi)");
      return Ok{};
    };
    if (c.do_crop) {
      for (Index r = 0; r < c.boundary_rows; ++r)
        ADAPT3R_RETURN_IF_ERROR(check_box("encoder.boundaries", e.boxes_.data() + 6 * r, r));
    }
    if (c.do_hand_crop)
      ADAPT3R_RETURN_IF_ERROR(check_box("encoder.hand_frame_boundaries", hand.data(), 0));
    ADAPT3R_TRY(e.extractor_, AttentionExtractor<Scalar>::load(ws, c.extractor));
    if (c.do_image) {
      ADAPT3R_TRY(e.backbone_,
                  backbone::ResNetLayer1<Scalar>::load(ws, "encoder.backbone.", c.backbone));
      ADAPT3R_TRY(e.fpn_, backbone::FeaturePyramid<Scalar>::load(
                              ws, "encoder.feature_pyramid.",
                              backbone::ResNetLayer1<Scalar>::out_channels, c.hidden_dim));
    } else {
      ws.ignore_prefix("encoder.backbone.");
      ws.ignore_prefix("encoder.feature_pyramid.");
    }
    ADAPT3R_TRY(e.lang_proj_, LangProj<Scalar>::load(ws, c.task.embed_dim, c.hidden_dim));
    if (!c.do_lang) ws.ignore_prefix("encoder.lang_proj.");
    ADAPT3R_TRY(e.proprio_norm_, ProprioNormalizer<Scalar>::load(ws, ws.config(), c.lowdim));
    return e;
  }

  [[nodiscard]] const EncoderConfig& config() const noexcept { return cfg_; }
  [[nodiscard]] const EncoderOptions& options() const noexcept { return opt_; }
  /// The proprioception keys' normalisation.
  [[nodiscard]] const ProprioNormalizer<Scalar>& proprio_normalizer() const noexcept {
    return proprio_norm_;
  }
  /// The loaded stages (benchmarks and tests run them alone).
  [[nodiscard]] const backbone::ResNetLayer1<Scalar>& image_backbone() const noexcept {
    return backbone_;
  }
  [[nodiscard]] const backbone::FeaturePyramid<Scalar>& feature_pyramid() const noexcept {
    return fpn_;
  }
  [[nodiscard]] const AttentionExtractor<Scalar>& extractor() const noexcept { return extractor_; }
  [[nodiscard]] Index perception_dim() const noexcept { return cfg_.extractor.out_channels; }
  [[nodiscard]] Index lowdim_dim() const noexcept { return cfg_.lowdim_encoder.output_size; }
  [[nodiscard]] Index task_dim() const noexcept { return cfg_.task.embed_dim; }

  /// The memory of a workspace for `threads` participants: exact, EncoderWorkspace::memory_bytes()
  /// of a workspace made for that count (its buffers, the per-call scratch, the FPS sampler).
  [[nodiscard]] WorkspaceSize workspace_size(int threads = 1) const noexcept {
    BufferLayout measure;
    EncoderWorkspace<Scalar> w;
    carve_workspace(w, measure, threads);
    return measure.size();
  }

  /// Makes a workspace that runs on `pool` (borrowed: it must outlive the workspace; nullptr = the
  /// calling thread alone), its buffers in one block it allocates. With the pool's thread count a
  /// divisor of a camera count > 1, cameras run side by side. An allocation failure is an error.
  [[nodiscard]] Result<EncoderWorkspace<Scalar>> make_workspace(ThreadPool* pool) const {
    const int T = pool ? pool->threads() : 1;
    ADAPT3R_TRY(Workspace block, Workspace::create(workspace_size(T).bytes()));
    return adopt_workspace(pool, std::move(block));
  }

  /// As make_workspace(pool), in the caller's `block` (not owned; at least workspace_size(pool
  /// threads).bytes(), 64-byte aligned: an error otherwise). Allocates nothing.
  [[nodiscard]] Result<EncoderWorkspace<Scalar>> make_workspace(ThreadPool* pool,
                                                                Span<std::byte> block) const {
    const int T = pool ? pool->threads() : 1;
    ADAPT3R_TRY(Workspace borrowed, Workspace::borrow(block, workspace_size(T).bytes()));
    return adopt_workspace(pool, std::move(borrowed));
  }

  /// As make_workspace(ThreadPool*), with a pool of `threads` participants that the workspace
  /// owns (1 = no pool): for running the encoder on its own.
  [[nodiscard]] Result<EncoderWorkspace<Scalar>> make_workspace(int threads = 1) const {
    ADAPT3R_TRY(std::unique_ptr<ThreadPool> owned, ThreadPool::create(threads));
    auto w = make_workspace(owned.get());
    if (w) w.value().owned_pool_ = std::move(owned);
    return w;
  }

  /// Lays w's buffers out in `layout` for `threads` participants and sets the pool w runs on
  /// (borrowed; nullptr = the calling thread): measuring (workspace_size) or carving a block. A
  /// composite workspace (the Policy's) calls it inside its own layout; w then uses that block.
  void carve_workspace(EncoderWorkspace<Scalar>& w, BufferLayout& layout, int threads,
                       ThreadPool* pool = nullptr) const noexcept {
    w.pool_ = pool;
    const EncoderConfig& c = cfg_;
    const int T = threads < 1 ? 1 : threads;
    const Index C = c.n_cam(), H = c.height, W = c.width, h = c.feature_height(),
                wd = c.feature_width();
    const Index N = c.cloud_points(), M = c.num_points, D = c.hidden_dim;
    const auto n = [](Index v) { return to_size(v); };
    w.camera_parallel_ = c.do_image && T > 1 && C >= T && C % T == 0;
    const Index cam_bufs = w.camera_parallel_ ? C : 1;
    WorkspaceSize cam_scratch;
    if (c.do_image) {
      const int per_cam_threads = w.camera_parallel_ ? 1 : T;
      cam_scratch.max(backbone_.workspace_size(H, W, per_cam_threads))
          .max(fpn_.workspace_size(h, wd, per_cam_threads));
    }
    w.camera_scratch_bytes_ = cam_scratch.bytes();
    WorkspaceSize rest;
    rest.max(extractor_.workspace_size(M, T))
        .max(lowdim_.workspace_size(1, T))
        .max(task_.workspace_size(T))
        .max(lang_proj_.workspace_size(T));
    const std::size_t start = layout.size_bytes();
    w.scratch_ =
        layout.take<std::byte>(std::max(w.camera_scratch_bytes_ * n(cam_bufs), rest.bytes()));
    w.cams_ = layout.take<CameraSetup<Scalar>>(n(C));
    w.depth_m_ = layout.take<Scalar>(n(C * H * W));
    if (c.do_image) {
      w.image_ = layout.take<Scalar>(n(cam_bufs * 3 * H * W));
      w.layer1_ =
          layout.take<Scalar>(n(cam_bufs * backbone::ResNetLayer1<Scalar>::out_channels * h * wd));
      w.fpn_ = layout.take<Scalar>(n(C * D * h * wd));
    }
    w.points_world_ = layout.take<Scalar>(n(N * 3));
    w.pos_ = layout.take<Scalar>(n(N * 3));
    w.points_hand_ = layout.take<Scalar>(n(N * 3));
    w.features_ = layout.take<Scalar>(n(N * D));
    w.keep_ = layout.take<std::uint8_t>(n(N));
    w.fps_idx_ = layout.take<std::int64_t>(n(M));
    w.sel_pos_ = layout.take<Scalar>(n(M * 3));
    if (c.do_pos && c.nerf) w.nerf_ = layout.take<Scalar>(n(M * D));
    w.point_feat_ = layout.take<Scalar>(n(M * c.extractor.in_channels));
    w.attention_ = layout.take<Scalar>(n(c.extractor.num_heads * M));
    w.sel_mask_ = layout.take<bool>(n(M));
    w.task_in_ = layout.take<Scalar>(n(c.task.type == TaskInput::vector ? c.task.input_dim : 0));
    w.task_token_ = layout.take<Scalar>(n(c.task.embed_dim));
    w.lang_ = layout.take<Scalar>(n(D));
    w.lowdim_in_ = layout.take<Scalar>(n(c.lowdim_dim));
    w.z_ = layout.take<Scalar>(n(c.extractor.out_channels));
    w.z_low_ = layout.take<Scalar>(n(c.lowdim_encoder.output_size));
    if (c.downsample != DownsampleMode::none)
      w.sampler_ = sampling::FarthestPointSampler<Scalar>(N, c.fps_dims(), layout);
    w.bytes_ = layout.size_bytes() - start;
  }

  /// Encodes one observation into w.perception(), w.lowdim() and w.task_token().
  ///
  /// @return ok; or a warning with finite, meaningful outputs: too_few_points (fewer points kept
  ///   than num_points: FPS then also picks zeroed points, which the pooling masks, as the
  ///   reference does), all_points_masked (the crops removed everything: z = final_projection(0),
  ///   where the reference gives NaN), no_valid_depth (every reading was 0 or not finite; the
  ///   crops then usually remove everything too);
  ///   or an error, with every output zero: observation_mismatch (camera count, image size or a
  ///   tensor's length differs from the model's), missing_input (a proprio key or task_emb),
  ///   task_id_out_of_range, index_out_of_range (injected fps_indices outside [0, N)),
  ///   invalid_intrinsics, invalid_pose (non-finite or non-rigid extrinsic / hand pose),
  ///   non_finite_input (NaN/inf in task_emb, proprioception or features, or reaching z),
  ///   non_finite_output (finite proprioception so far outside the normalizer's limits that
  ///   normalising it overflows).
  /// Never allocates, never throws.
  [[nodiscard]] Status encode(const Observation& obs, EncoderWorkspace<Scalar>& w) const noexcept {
    using Clock = std::chrono::steady_clock;
    auto t0 = Clock::now();
    const auto lap = [&](double& slot) noexcept {
      if (!w.time_stages) return;
      const auto t1 = Clock::now();
      slot = std::chrono::duration<double, std::milli>(t1 - t0).count();
      t0 = t1;
    };
    w.timings_ = EncoderTimings{};
    w.kept_ = 0;
    Status s = check(obs, w);
    if (s != Status::ok) return fail(w, s);
    bool any_depth = false;
    if ((s = geometry(obs, w, any_depth)) != Status::ok) return fail(w, s);
    lap(w.timings_.geometry);
    features(obs, w);
    lap(w.timings_.backbone);
    if ((s = sample(obs, w)) != Status::ok) return fail(w, s);
    lap(w.timings_.sampling);
    if ((s = tokens(obs, w)) != Status::ok) return fail(w, s);
    lap(w.timings_.tokens);
    s = pool_points(w);
    if (s != Status::ok && s != Status::fully_masked) return fail(w, s);
    lap(w.timings_.pooling);

    if (!any_depth) return Status::no_valid_depth;
    if (w.kept_ == 0) return Status::all_points_masked;
    if (w.kept_ < cfg_.num_points && cfg_.downsample != DownsampleMode::none)
      return Status::too_few_points;
    return Status::ok;
  }

  /// FLOPs of one encode() at the reference's count: every convolution of the backbone and the
  /// FPN for every camera, the extractor's MLPs over num_points points, the attention and the
  /// final projection, the token MLPs (2 FLOPs per multiply-accumulate). FPS and the geometry
  /// are not counted.
  [[nodiscard]] double flops() const noexcept {
    const EncoderConfig& c = cfg_;
    const auto d = [](Index v) { return static_cast<double>(v); };
    double macs = 0;
    if (c.do_image)
      macs += d(c.n_cam()) * (backbone_.macs(c.height, c.width) +
                              fpn_.macs(c.feature_height(), c.feature_width()));
    const double M = d(c.num_points), Fi = d(c.extractor.in_channels),
                 hd = d(c.extractor.hidden_dim);
    const double nq = d(c.extractor.num_heads);
    macs += 2 * M * (Fi * hd + 3 * hd * hd);        // K and V MLPs
    macs += 2 * nq * M * hd;                        // scores and the weighted sum
    macs += nq * hd * d(c.extractor.out_channels);  // final projection
    macs += d(c.lowdim_dim) * d(c.lowdim_encoder.output_size);
    if (c.task.type == TaskInput::vector) macs += d(c.task.input_dim) * d(c.task.embed_dim);
    if (c.do_lang && !lang_proj_.is_identity()) macs += d(c.task.embed_dim) * d(c.hidden_dim);
    return 2 * macs;
  }

 private:
  // Validates the observation against the model; on ok, w holds its poses in Scalar (the
  // cameras and T_hand_world), converted once here for every later stage.
  Status check(const Observation& obs, EncoderWorkspace<Scalar>& w) const noexcept {
    const EncoderConfig& c = cfg_;
    const auto n = [](Index v) { return to_size(v); };
    const std::size_t C = n(c.n_cam()), px = n(c.height * c.width);
    if (obs.n_cam != C || obs.height != n(c.height) || obs.width != n(c.width))
      return Status::observation_mismatch;
    const std::size_t depth =
        obs.depth_format == DepthFormat::u16_millimetres ? obs.depth_mm.size() : obs.depth_m.size();
    if (obs.rgb.size() != C * px * 3 || depth != C * px || obs.intrinsics.size() != C * 9 ||
        obs.extrinsics.size() != C * 16 || obs.hand_mat_inv.size() != 16)
      return Status::observation_mismatch;
    if (c.task.type == TaskInput::vector) {
      if (obs.task_emb.empty()) return Status::missing_input;
      if (obs.task_emb.size() != n(c.task.input_dim)) return Status::observation_mismatch;
      if (!all_finite(obs.task_emb)) return Status::non_finite_input;
    } else if (obs.task_id < 0 || obs.task_id >= c.task.n_tasks) {
      return Status::task_id_out_of_range;
    }
    if (c.do_crop && (obs.task_id < 0 || obs.task_id >= c.boundary_rows))
      return Status::task_id_out_of_range;
    for (const auto& [key, dim] : c.lowdim) {
      const Span<const float> v = obs.find_proprio(key);
      if (v.empty()) return Status::missing_input;
      if (v.size() != n(dim)) return Status::observation_mismatch;
      if (!all_finite(v)) return Status::non_finite_input;
    }
    if (!obs.features.empty()) {
      const auto& sh = obs.features.shape;
      if (obs.features.rank != 4 || sh[0] != C || sh[1] != n(c.hidden_dim) ||
          sh[2] != n(c.feature_height()) || sh[3] != n(c.feature_width()))
        return Status::observation_mismatch;
      if (!all_finite(obs.features.span())) return Status::non_finite_input;
    }
    if (!obs.fps_indices.empty()) {
      if (obs.fps_indices.size() != n(c.num_points)) return Status::observation_mismatch;
      for (std::int64_t i : obs.fps_indices)
        if (i < 0 || i >= c.cloud_points()) return Status::index_out_of_range;
    }
    // Poses: finite and rigid (a float32 rotation passes at 1e-3; anything else is a caller bug
    // the reference would silently turn into a distorted cloud).
    if (!all_finite(obs.hand_mat_inv) || !all_finite(obs.extrinsics)) return Status::invalid_pose;
    w.T_hand_world_ = obs.T_hand_world<Scalar>();
    if (w.T_hand_world_.validate(Scalar(1e-3)) != Status::ok) return Status::invalid_pose;
    // A lens (real sensors): finite coefficients for every camera, else invalid_intrinsics.
    if (!obs.distortion.empty() && obs.distortion.size() != 5 * C)
      return Status::observation_mismatch;
    if (!all_finite(obs.distortion)) return Status::invalid_intrinsics;
    for (std::size_t cam = 0; cam < C; ++cam) {
      const CameraSetup<Scalar>& setup = w.cams_[cam] = obs.camera<Scalar>(cam);
      if (setup.T_world_camera.validate(Scalar(1e-3)) != Status::ok) return Status::invalid_pose;
      if (!all_finite(Span<const float>(obs.intrinsics.data() + 9 * cam, 9)) ||
          setup.intrinsics.validate() != Status::ok)
        return Status::invalid_intrinsics;
    }
    return Status::ok;
  }

  // Geometry: depth → metres, world point map of the resized grid, crops, zeroing, hand frame.
  Status geometry(const Observation& obs, EncoderWorkspace<Scalar>& w,
                  bool& any_depth) const noexcept {
    const EncoderConfig& c = cfg_;
    const Index H = c.height, W = c.width, h = c.feature_height(), wd = c.feature_width();
    const Index N = c.cloud_points();
    const auto n = [](Index v) { return to_size(v); };
    DepthDecoding<Scalar> dd;
    dd.division = opt_.depth_division;
    dd.u16_units_per_metre = static_cast<Scalar>(obs.depth_units_per_metre);
    const Span<Scalar> depth_m(w.depth_m_.data(), w.depth_m_.size());
    const Status sd = obs.depth_format == DepthFormat::u16_millimetres
                          ? decode_depth<Scalar>(obs.depth_mm, depth_m, Span<std::uint8_t>(), dd)
                          : decode_depth<Scalar>(obs.depth_m, depth_m, Span<std::uint8_t>(), dd);
    if (sd == Status::invalid_argument) return Status::observation_mismatch;
    for (Scalar d : w.depth_m_) any_depth = any_depth || d != Scalar(0);
    bool has_lens = false;
    for (const CameraSetup<Scalar>& cam : w.cams_)
      has_lens |= cam.lens.model != DistortionModel::none;
    const Status sg = deproject_to_world_resized(
        Span<const CameraSetup<Scalar>>(w.cams_.data(), w.cams_.size()), n(H), n(W),
        Span<const Scalar>(w.depth_m_.data(), w.depth_m_.size()), n(h), n(wd),
        Span<Scalar>(w.points_world_.data(), w.points_world_.size()), NearestRule::floor,
        // The reference's fp16 geometry has no lens model: with a lens, the native path.
        c.fp16 && !has_lens ? DeprojectPrecision::reference_fp16 : DeprojectPrecision::native);
    if (sg != Status::ok && sg != Status::non_finite_input) return sg;
    const Span<const Scalar> world(w.points_world_.data(), w.points_world_.size());
    const Span<std::uint8_t> keep(w.keep_.data(), w.keep_.size());
    std::fill(w.keep_.begin(), w.keep_.end(), std::uint8_t(1));
    if (c.do_crop) {
      const Scalar* b = boxes_.data() + obs.task_id * 6;
      Box3<Scalar> box;
      box.lo = Eigen::Matrix<Scalar, 3, 1>(b[0], b[1], b[2]);
      box.hi = Eigen::Matrix<Scalar, 3, 1>(b[3], b[4], b[5]);
      (void)crop_box(world, box, keep);
    }
    if (c.do_hand_crop) (void)crop_hand_box(world, w.T_hand_world_, hand_box_, keep);
    for (std::uint8_t k : w.keep_) w.kept_ += k;
    std::copy(w.points_world_.begin(), w.points_world_.end(), w.pos_.begin());
    (void)zero_masked(Span<Scalar>(w.pos_.data(), w.pos_.size()),
                      Span<const std::uint8_t>(w.keep_.data(), n(N)));
    if (c.hand_frame)
      (void)transform_points(w.T_hand_world_, Span<const Scalar>(w.pos_.data(), w.pos_.size()),
                             Span<Scalar>(w.points_hand_.data(), w.points_hand_.size()));
    else
      std::copy(w.pos_.begin(), w.pos_.end(), w.points_hand_.begin());
    return Status::ok;
  }

  // Image features, point-major [N, D], zeroed where masked: the observation's own maps or the
  // 2D backbone + FPN.
  void features(const Observation& obs, EncoderWorkspace<Scalar>& w) const noexcept {
    const EncoderConfig& c = cfg_;
    if (!c.do_image) return;
    const Index C = c.n_cam(), hw = c.feature_height() * c.feature_width(), N = c.cloud_points(),
                D = c.hidden_dim;
    const auto n = [](Index v) { return to_size(v); };
    if (!obs.features.empty()) {
      for (Index cam = 0; cam < C; ++cam)
        for (Index d = 0; d < D; ++d)
          for (Index p = 0; p < hw; ++p)
            w.features_[n((cam * hw + p) * D + d)] =
                static_cast<Scalar>(obs.features.data[n((cam * D + d) * hw + p)]);
    } else {
      run_backbone(obs, w, w.pool_);
      to_point_major(w);
    }
    for (Index i = 0; i < N; ++i)
      if (!w.keep_[n(i)]) std::fill_n(w.features_.data() + i * D, n(D), Scalar(0));
  }

  // Downsampling (FPS, the identity or injected indices), the gather and the per-point inputs
  // [pos, image, language]; the language columns are filled by tokens().
  Status sample(const Observation& obs, EncoderWorkspace<Scalar>& w) const noexcept {
    const EncoderConfig& c = cfg_;
    const Index N = c.cloud_points(), M = c.num_points, D = c.hidden_dim;
    const auto n = [](Index v) { return to_size(v); };
    if (!obs.fps_indices.empty()) {
      std::copy(obs.fps_indices.begin(), obs.fps_indices.end(), w.fps_idx_.begin());
    } else if (c.downsample == DownsampleMode::none) {
      for (Index m = 0; m < M; ++m) w.fps_idx_[n(m)] = m;
    } else {
      sampling::FpsOptions fo;
      fo.tie_rule = opt_.fps_tie_rule;
      const sampling::PointsView<Scalar> pts =
          c.downsample == DownsampleMode::feat
              ? sampling::PointsView<Scalar>(w.features_.data(), N, c.fps_dims(), D, 1)
              : sampling::PointsView<Scalar>(w.points_hand_.data(), N, 3, 3, 1);
      const sampling::FpsResult r =
          w.sampler_.sample(pts, M, Span<std::int64_t>(w.fps_idx_.data(), n(M)), fo, {}, w.pool_);
      if (!r.ok()) return r.status;
    }
    for (Index m = 0; m < M; ++m) {
      const auto i = to_size(w.fps_idx_[n(m)]);
      for (std::size_t k = 0; k < 3; ++k) w.sel_pos_[n(m) * 3 + k] = w.points_hand_[3 * i + k];
      w.sel_mask_[n(m)] = w.keep_[i] != 0;
    }
    if (c.do_pos && c.nerf) {
      FourierEncoding fe;
      fe.num_frequencies = static_cast<int>(D / 6);
      fe.variant = opt_.fourier;
      const Status sf = fourier_encode(Span<const Scalar>(w.sel_pos_.data(), w.sel_pos_.size()),
                                       Span<Scalar>(w.nerf_.data(), w.nerf_.size()), fe);
      if (sf != Status::ok) return sf;
    }
    const Index F = c.extractor.in_channels, P = c.pos_channels();
    for (Index m = 0; m < M; ++m) {
      Scalar* row = w.point_feat_.data() + m * F;
      if (P > 0)
        std::copy_n(c.nerf ? w.nerf_.data() + m * D : w.sel_pos_.data() + m * 3, n(P), row);
      if (c.do_image) std::copy_n(w.features_.data() + w.fps_idx_[n(m)] * D, n(D), row + P);
    }
    if (c.do_rgb) {
      // After position, image and language (configs.md §3); the language block is filled later.
      const Index off = P + (c.do_image ? D : 0) + (c.do_lang ? D : 0);
      const Status sr =
          point_rgb<Scalar>(obs.rgb, c.n_cam(), c.height, c.width, c.feature_height(),
                            c.feature_width(), Span<const std::int64_t>(w.fps_idx_.data(), n(M)),
                            Span<const std::uint8_t>(w.keep_.data(), n(N)),
                            Span<Scalar>(w.point_feat_.data() + off, w.point_feat_.size() - n(off)),
                            F, opt_.rgb_division);
      if (sr != Status::ok) return sr;
    }
    return Status::ok;
  }

  // The task token and its language projection (tiled onto every point), and the proprioception
  // token: normalised per key, concatenated in config order.
  Status tokens(const Observation& obs, EncoderWorkspace<Scalar>& w) const noexcept {
    const EncoderConfig& c = cfg_;
    const Index M = c.num_points, D = c.hidden_dim, F = c.extractor.in_channels,
                P = c.pos_channels();
    const auto n = [](Index v) { return to_size(v); };
    ThreadPool* pool = w.pool_;
    const Span<std::byte> scratch = w.scratch_;
    Status s = Status::ok;
    if (c.task.type == TaskInput::vector) {
      std::transform(obs.task_emb.begin(), obs.task_emb.end(), w.task_in_.begin(),
                     [](float v) { return static_cast<Scalar>(v); });
      s = task_.forward(w.task_in_.data(), w.task_token_.data(), scratch, pool);
    } else {
      s = task_.forward(obs.task_id, w.task_token_.data());
    }
    if (s != Status::ok) return s;
    if (c.do_lang) {
      s = lang_proj_.forward(w.task_token_.data(), w.lang_.data(), scratch, pool);
      if (s != Status::ok) return s;
      const Index off = P + (c.do_image ? D : 0);
      for (Index m = 0; m < M; ++m)
        std::copy_n(w.lang_.data(), n(D), w.point_feat_.data() + m * F + off);
    }
    Index off = 0;
    for (std::size_t k = 0; k < c.lowdim.size(); ++k) {
      const Span<const float> raw = obs.find_proprio(c.lowdim[k].first);
      Scalar* dst = w.lowdim_in_.data() + off;
      for (std::size_t i = 0; i < raw.size(); ++i) dst[i] = static_cast<Scalar>(raw[i]);
      s = proprio_norm_.normalize(k, Span<const Scalar>(dst, raw.size()), dst);
      if (s != Status::ok) return s;
      off += c.lowdim[k].second;
    }
    return lowdim_.forward(w.lowdim_in_.data(), 1, w.z_low_.data(), scratch, pool);
  }

  // Attention pooling of the sampled points into z.
  Status pool_points(EncoderWorkspace<Scalar>& w) const noexcept {
    return extractor_.forward(w.point_feat_.data(), cfg_.num_points, w.sel_mask_.data(),
                              w.z_.data(), w.scratch_, w.pool_,
                              w.record_attention ? w.attention_.data() : nullptr);
  }

  static Status fail(EncoderWorkspace<Scalar>& w, Status s) noexcept {
    for (auto* v : {&w.z_, &w.z_low_, &w.task_token_}) std::fill(v->begin(), v->end(), Scalar(0));
    return s;
  }

  // Stem + layer1 + FPN of every camera; cameras side by side when the workspace says so.
  void run_backbone(const Observation& obs, EncoderWorkspace<Scalar>& w,
                    ThreadPool* pool) const noexcept {
    const EncoderConfig& c = cfg_;
    const Index H = c.height, W = c.width, hw = c.feature_height() * c.feature_width();
    const auto n = [](Index v) { return to_size(v); };
    // layer1 → FPN as panels where they fit: the FPN's 1×1 then reads them without packing.
    const nn::FeatureLayout l1_layout = fpn_.accepts_panels(c.feature_height(), c.feature_width())
                                            ? nn::FeatureLayout::panels
                                            : nn::FeatureLayout::planes;
    const auto one = [&](Index cam, Index buf, ThreadPool* p) noexcept {
      Scalar* image = w.image_.data() + buf * 3 * H * W;
      Scalar* l1 = w.layer1_.data() + buf * backbone::ResNetLayer1<Scalar>::out_channels * hw;
      (void)backbone::normalize_input<Scalar>(
          Span<const std::uint8_t>(obs.rgb.data() + n(cam * H * W * 3), n(H * W * 3)), H, W,
          Span<Scalar>(image, n(3 * H * W)), backbone::input_normalization(c.backbone),
          opt_.rgb_division);
      const Span<std::byte> scratch =
          w.scratch_.subspan(n(buf) * w.camera_scratch_bytes_, w.camera_scratch_bytes_);
      backbone_.forward(image, H, W, l1, scratch, p, l1_layout);
      fpn_.forward(l1, c.feature_height(), c.feature_width(),
                   w.fpn_.data() + cam * c.hidden_dim * hw, scratch, p, l1_layout);
    };
    if (w.camera_parallel_) {
      pool->for_each_task(n(c.n_cam()), [&](std::size_t cam) {
        one(static_cast<Index>(cam), static_cast<Index>(cam), nullptr);
      });
    } else {
      for (Index cam = 0; cam < c.n_cam(); ++cam) one(cam, 0, pool);
    }
  }

  // FPN maps [C][D][hw] → point-major features [C·hw, D].
  void to_point_major(EncoderWorkspace<Scalar>& w) const noexcept {
    const EncoderConfig& c = cfg_;
    const Index D = c.hidden_dim, hw = c.feature_height() * c.feature_width();
    for (Index cam = 0; cam < c.n_cam(); ++cam) {
      const Scalar* src = w.fpn_.data() + cam * D * hw;
      Scalar* dst = w.features_.data() + cam * hw * D;
      for (Index d = 0; d < D; ++d)
        for (Index p = 0; p < hw; ++p) dst[p * D + d] = src[d * hw + p];
    }
  }

  // Carves a workspace out of `block` (owned or borrowed).
  Result<EncoderWorkspace<Scalar>> adopt_workspace(ThreadPool* pool, Workspace block) const {
    EncoderWorkspace<Scalar> w;
    w.block_ = std::move(block);
    BufferLayout layout(w.block_.memory());
    carve_workspace(w, layout, pool ? pool->threads() : 1, pool);
    return w;
  }

  EncoderConfig cfg_;
  EncoderOptions opt_;
  TaskEncoder<Scalar> task_;
  MLPProj<Scalar> lowdim_;
  std::vector<Scalar> boxes_;
  Box3<Scalar> hand_box_;
  AttentionExtractor<Scalar> extractor_;
  backbone::ResNetLayer1<Scalar> backbone_;
  backbone::FeaturePyramid<Scalar> fpn_;
  LangProj<Scalar> lang_proj_;
  ProprioNormalizer<Scalar> proprio_norm_;
};

}  // namespace adapt3r::encoder
