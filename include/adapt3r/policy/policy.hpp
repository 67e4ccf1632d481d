// SPDX-License-Identifier: MIT
// Policy: a whole trained Adapt3R policy (encoder + ACT, BAKU or Diffusion Policy head +
// normalizer + temporal aggregation) loaded from one adapt3r model file.
#pragma once

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <type_traits>
#include <utility>
#include <variant>
#include <vector>

#include "adapt3r/compute/workspace.hpp"
#include "adapt3r/config.hpp"
#include "adapt3r/core/finite.hpp"
#include "adapt3r/core/index.hpp"
#include "adapt3r/core/result.hpp"
#include "adapt3r/core/span.hpp"
#include "adapt3r/core/status.hpp"
#include "adapt3r/encoder/adapt3r_encoder.hpp"
#include "adapt3r/geometry/rigid_transform.hpp"
#include "adapt3r/heads/act.hpp"
#include "adapt3r/heads/baku.hpp"
#include "adapt3r/heads/diffusion_policy.hpp"
#include "adapt3r/heads/head_inputs.hpp"
#include "adapt3r/model/weight_store.hpp"
#include "adapt3r/observation/observation.hpp"
#include "adapt3r/policy/action_normalizer.hpp"
#include "adapt3r/policy/noise.hpp"
#include "adapt3r/policy/policy_config.hpp"
#include "adapt3r/policy/rotation_6d.hpp"
#include "adapt3r/policy/temporal_aggregation.hpp"

namespace adapt3r::policy {

/// The action decoders a model file may name. Each alternative has the interface of
/// heads/head_inputs.hpp and its `head.type` as kType; adding a head is its header plus one entry
/// here (docs/heads.md, "How to add a head").
template <class Scalar>
using AnyHead = std::variant<heads::ActHead<Scalar>, heads::BakuHead<Scalar>,
                             heads::DiffusionPolicyHead<Scalar>>;

namespace detail {

// The `head.type` names of AnyHead's alternatives, in order.
template <class Scalar, std::size_t... I>
std::vector<std::string> head_types(std::index_sequence<I...>) {
  return {std::variant_alternative_t<I, AnyHead<Scalar>>::kType...};
}
template <class Scalar>
std::vector<std::string> head_types() {
  return head_types<Scalar>(std::make_index_sequence<std::variant_size_v<AnyHead<Scalar>>>{});
}

// Loads into `out` the alternative of AnyHead whose kType is `type` (one of head_types()).
// (Emplaced in place: a variant temporary inside a Result trips GCC 12's -Wmaybe-uninitialized.)
template <class Scalar, std::size_t I = 0>
VoidResult load_head(AnyHead<Scalar>& out, const std::string& type, model::WeightStore& ws,
                     const model::ConfigReader& head, const heads::HeadLoadOptions& options) {
  if constexpr (I == std::variant_size_v<AnyHead<Scalar>>) {
    return head.unsupported("type", "= " + type + " is not a head the runtime implements");
  } else {
    using Head = std::variant_alternative_t<I, AnyHead<Scalar>>;
    if (type != Head::kType) return load_head<Scalar, I + 1>(out, type, ws, head, options);
    ADAPT3R_TRY(auto h, Head::load(ws, head, options));
    out.template emplace<I>(std::move(h));
    return Ok{};
  }
}

}  // namespace detail

/// Load-time choices the model file does not fix.
struct PolicyOptions {
  encoder::EncoderOptions encoder;
  /// The heads' load options (Diffusion Policy: storage of the UNet weights; full = float32,
  /// the parity reference).
  heads::HeadLoadOptions head;
  /// Diffusion Policy: seed of the initial-noise generator used when the observation carries no
  /// `noise` (reset() restarts the stream).
  std::uint64_t noise_seed = 0;
  /// Evaluation-time overrides of the model file's `policy.temporal_agg` and
  /// `policy.action_horizon` (the authors evaluate the same checkpoint with
  /// `+overrides.temporal_agg=false` and `algo.action_horizon=N`); unset keeps the file's value.
  std::optional<bool> temporal_agg;
  std::optional<std::ptrdiff_t> action_horizon;  ///< in [1, chunk_size]

  /// The one switch for a device's arithmetic (encoder::Arithmetic): cuda reproduces a CUDA
  /// evaluation of the same checkpoint where its result is decided by a rule, not by rounding
  /// (EncoderOptions::for_arithmetic: the divisions and the FPS ties, which move masks and the
  /// sampled set); the GPU's summation orders (and TF32 convolutions on GPUs that use them) are
  /// not reproduced, so the floats agree with a CUDA run to tolerance, not bit for bit.
  [[nodiscard]] static PolicyOptions for_arithmetic(encoder::Arithmetic a) noexcept {
    PolicyOptions o;
    o.encoder = encoder::EncoderOptions::for_arithmetic(a);
    return o;
  }
};

/// Wall time of the last call, milliseconds.
struct PolicyTimings {
  double encode = 0, head = 0;
  [[nodiscard]] double total() const noexcept { return encode + head; }
};

template <class Scalar>
class Policy;

/// Everything one controller thread needs: its ThreadPool (which the encoder and the head
/// borrow), the encoder's workspace, the head's scratch, the chunk buffers and the episode state
/// (temporal aggregation or the action queue, the noise generator). Every buffer is carved from
/// one block (Policy::workspace_size(threads) bytes), allocated by Policy::make_workspace or handed
/// in by the caller. One per thread; act() and predict_chunk() never allocate.
template <class Scalar>
class PolicyWorkspace {
 public:
  /// The encoder's outputs and inspection buffers of the last query.
  [[nodiscard]] encoder::EncoderWorkspace<Scalar>& encoder() noexcept { return enc_; }
  [[nodiscard]] const encoder::EncoderWorkspace<Scalar>& encoder() const noexcept { return enc_; }
  /// The last predicted chunk [C, A], un-normalised / in the normalised space.
  [[nodiscard]] Span<const Scalar> chunk() const noexcept { return chunk_; }
  [[nodiscard]] Span<const Scalar> chunk_normalized() const noexcept { return chunk_norm_; }
  [[nodiscard]] const PolicyTimings& timings() const noexcept { return timings_; }
  /// Participants of the workspace's ThreadPool (1: the calling thread alone).
  [[nodiscard]] int threads() const noexcept { return pool_ ? pool_->threads() : 1; }
  /// Fill timings() (and the encoder's stage timings).
  void time_stages(bool on) noexcept {
    enc_.time_stages = on;
    time_ = on;
  }
  /// Bytes of the block every buffer is carved from (the encoder's buffers, scratch and FPS
  /// sampler, the head's scratch, the chunk buffers, the aggregation history of C·C·A doubles and
  /// the action queue): exactly Policy::workspace_size(threads()).bytes(). The thread pool's
  /// threads and their stacks are not counted.
  [[nodiscard]] std::size_t memory_bytes() const noexcept { return block_.size_bytes(); }
  /// False when the block is the caller's (make_workspace(block, threads)).
  [[nodiscard]] bool owns_memory() const noexcept { return block_.owns_memory(); }

 private:
  friend class Policy<Scalar>;
  std::unique_ptr<ThreadPool> pool_;  // declared first: destroyed after everything that borrows it
  Workspace block_;
  encoder::EncoderWorkspace<Scalar> enc_;
  Span<std::byte> head_;
  Span<Scalar> chunk_norm_, chunk_, noise_;
  Span<Scalar> row_;   // a popped network row before its conversion (rotation_6d)
  Span<double> mean_;  // the aggregated network row before its conversion (rotation_6d)
  policy::NormalNoise rng_;
  std::optional<TemporalAggregator<Scalar>> agg_;  // set by make_workspace
  std::optional<ActionQueue<Scalar>> queue_;
  PolicyTimings timings_;
  bool time_ = false;
};

/// A trained Adapt3R policy at inference, as the authors' ChunkPolicy.get_action runs it
/// (heads.md §1): encode the observation, decode a chunk of C actions in the normalised space,
/// un-normalise, then either average every still-valid prediction for the current step
/// (temporal_agg, the default: the model is queried every step) or execute action_horizon
/// actions of each chunk (the queue).
///
/// Thread-safety: immutable after load(). act()/predict_chunk() are const; share one Policy
/// between threads and give each thread its own PolicyWorkspace (which carries the episode
/// state). A workspace must not be used by two threads at once.
template <class Scalar>
class Policy {
 public:
  using Index = std::ptrdiff_t;

  Policy() = default;

  /// Loads a model file written by tools/export_checkpoint.py (or model::write_demo_model).
  /// Errors name the file's field or tensor, with expected and actual shape; every tensor of the
  /// file must be used by the configured model.
  [[nodiscard]] static Result<Policy> load(const std::string& path,
                                           const PolicyOptions& options = {}) {
    auto ws = model::WeightStore::open(path);
    if (!ws) {
      Error e = ws.error();
      e.message = path + ": " + e.message;
      return e;
    }
    return load(ws.value(), options);
  }

  /// Loads from model-file bytes already in memory (no file system: e.g. a model linked into the
  /// binary or read from flash). The tensors are copied; `model_bytes` may be dropped afterwards.
  [[nodiscard]] static Result<Policy> load_from_memory(Span<const std::byte> model_bytes,
                                                       const PolicyOptions& options = {}) {
    ADAPT3R_TRY(auto file, io::Safetensors::parse(model_bytes));
    ADAPT3R_TRY(auto ws, model::WeightStore::from(std::move(file)));
    return load(ws, options);
  }

  /// Loads from an opened store (the tensors are copied; the store may be dropped afterwards).
  [[nodiscard]] static Result<Policy> load(model::WeightStore& ws,
                                           const PolicyOptions& options = {}) {
    Policy p;
    p.opt_ = options;
    const model::ConfigReader root = ws.config();
    ADAPT3R_TRY(p.cfg_, PolicyConfig::read(root));
    if (options.temporal_agg) p.cfg_.temporal_agg = *options.temporal_agg;
    if (options.action_horizon) {
      const std::ptrdiff_t h = *options.action_horizon;
      if (h < 1 || h > p.cfg_.chunk_size)
        return make_error(ErrorCode::invalid_argument,
                          "PolicyOptions.action_horizon: expected in [1, " +
                              std::to_string(p.cfg_.chunk_size) + "] (the chunk size), got " +
                              std::to_string(h));
      p.cfg_.action_horizon = h;
    }
    ADAPT3R_TRY(p.encoder_, encoder::Adapt3REncoder<Scalar>::load(ws, options.encoder));
    ADAPT3R_TRY(auto head, root.object("head"));
    ADAPT3R_TRY(auto type, head.choice("type", detail::head_types<Scalar>()));
    ADAPT3R_RETURN_IF_ERROR(detail::load_head<Scalar>(p.head_, type, ws, head, options.head));
    const Index C = p.visit_head([](const auto& h) { return h.chunk_size(); });
    const Index A = p.visit_head([](const auto& h) { return h.action_dim(); });
    const PolicyConfig& pc = p.cfg_;
    if (C != pc.chunk_size || A != pc.action_dim)
      return make_error(ErrorCode::invalid_config,
                        "adapt3r.config: head chunk_size/action_dim (" + std::to_string(C) + ", " +
                            std::to_string(A) + ") differ from policy's (" +
                            std::to_string(pc.chunk_size) + ", " + std::to_string(pc.action_dim) +
                            ")");
    ADAPT3R_TRY(p.actions_, ActionNormalizer<Scalar>::load(ws, root, C, A));
    ADAPT3R_RETURN_IF_ERROR(ws.check_all_used());
    return p;
  }

  /// The head's `head.type` ("act", "baku", "diffusion_policy").
  [[nodiscard]] const char* head_type() const noexcept {
    return visit_head([](const auto& h) { return std::decay_t<decltype(h)>::kType; });
  }
  [[nodiscard]] const PolicyConfig& config() const noexcept { return cfg_; }
  [[nodiscard]] Index chunk_size() const noexcept { return cfg_.chunk_size; }
  /// A_net: the width of the network's rows (predict_chunk, the aggregation history).
  [[nodiscard]] Index action_dim() const noexcept { return cfg_.action_dim; }
  /// A_out: the width of act()'s action (A_net, or A_net − 3 when a 6-D rotation is converted
  /// to axis-angle).
  [[nodiscard]] Index output_dim() const noexcept { return cfg_.output_dim(); }
  [[nodiscard]] bool temporal_agg() const noexcept { return cfg_.temporal_agg; }
  [[nodiscard]] Index action_horizon() const noexcept { return cfg_.action_horizon; }
  /// The action side of the normalizer (the encoder has the proprioception side).
  [[nodiscard]] const ActionNormalizer<Scalar>& action_normalizer() const noexcept {
    return actions_;
  }
  [[nodiscard]] const encoder::Adapt3REncoder<Scalar>& encoder() const noexcept { return encoder_; }
  /// The head, or nullptr if the policy has another one (e.g. head<heads::ActHead<float>>()).
  template <class Head>
  [[nodiscard]] const Head* head() const noexcept {
    return std::get_if<Head>(&head_);
  }
  /// Calls f(head) with the loaded head, whichever it is, and returns f's result.
  template <class F>
  decltype(auto) visit_head(F&& f) const {
    return std::visit(std::forward<F>(f), head_);
  }
  /// FLOPs of one query (encoder + head; DP: all denoising steps).
  [[nodiscard]] double flops() const noexcept {
    return encoder_.flops() + visit_head([](const auto& h) { return h.flops(); });
  }

  /// The memory of a workspace for `threads` participants (exact: PolicyWorkspace::memory_bytes()).
  /// A controller with a static memory pool asks this first and hands make_workspace its block.
  [[nodiscard]] WorkspaceSize workspace_size(int threads = 1) const noexcept {
    BufferLayout measure;
    PolicyWorkspace<Scalar> w;
    carve_workspace(w, measure, threads < 1 ? 1 : threads);
    return measure.size();
  }

  /// Makes a workspace for `threads` participants (1 = no threads), its buffers in one block it
  /// allocates, and resets its episode. An allocation failure is an error, never a throw.
  [[nodiscard]] Result<PolicyWorkspace<Scalar>> make_workspace(int threads = 1) const {
    PolicyWorkspace<Scalar> w;
    ADAPT3R_TRY(w.pool_, ThreadPool::create(threads));
    ADAPT3R_TRY(w.block_, Workspace::create(workspace_size(w.threads()).bytes()));
    return adopt(std::move(w));
  }

  /// As make_workspace(threads), in the caller's `block` (not owned: it must outlive the
  /// workspace; at least workspace_size(threads).bytes(), 64-byte aligned, else an error naming
  /// both sizes). With threads = 1 this allocates nothing at all.
  [[nodiscard]] Result<PolicyWorkspace<Scalar>> make_workspace(Span<std::byte> block,
                                                               int threads = 1) const {
    PolicyWorkspace<Scalar> w;
    ADAPT3R_TRY(w.pool_, ThreadPool::create(threads));
    ADAPT3R_TRY(w.block_, Workspace::borrow(block, workspace_size(w.threads()).bytes()));
    return adopt(std::move(w));
  }

  /// Starts a new episode on `w` (the reference's policy.reset()): forgets the aggregation
  /// history / the queued actions and restarts the noise stream.
  void reset(PolicyWorkspace<Scalar>& w) const noexcept {
    if (w.agg_) w.agg_->reset();
    if (w.queue_) w.queue_->reset();
    w.rng_.reseed(opt_.noise_seed);
  }

  /// Encodes `obs` and decodes one chunk: out [C, A], un-normalised, before aggregation.
  /// Diffusion Policy starts from the observation's `noise` [C, A] if present, else from the
  /// workspace's generator.
  /// @return the encoder's status (see Adapt3REncoder::encode; is_usable() tells whether `out`
  ///   is meaningful) or the head's; non_finite_output when un-normalising a finite chunk
  ///   overflows; observation_mismatch for a `noise` of the wrong shape.
  ///   When !is_usable(status), out holds zeros. Never allocates, never throws.
  [[nodiscard]] Status predict_chunk(const Observation& obs, PolicyWorkspace<Scalar>& w,
                                     Span<Scalar> out) const noexcept {
    ADAPT3R_ASSERT(out.size() == w.chunk_.size(),
                   "Policy::predict_chunk: out must hold chunk_size * action_dim values");
    const Status s = query(obs, w);
    std::copy(w.chunk_.begin(), w.chunk_.end(), out.begin());
    return s;
  }

  /// One environment step: the action [A_out] to execute now. With temporal aggregation,
  /// queries the model and returns the mean of every still-valid prediction for this step;
  /// otherwise queries only when the queue of action_horizon actions is empty. Absolute actions
  /// with a 6-D rotation are converted last, as the authors' final_postprocess_actions does: the
  /// double mean in double, a queued float row in Scalar (configs.md §1.2).
  /// @return as predict_chunk, or degenerate_rotation / non_finite_input from the conversion.
  ///   When a query is not usable, nothing is added to the episode state and `action` is zeros
  ///   (the delta-action "hold still"; with absolute actions the caller must not execute it).
  ///   Never allocates or throws.
  [[nodiscard]] Status act(const Observation& obs, PolicyWorkspace<Scalar>& w,
                           Span<Scalar> action) const noexcept {
    ADAPT3R_ASSERT(action.size() == to_size(output_dim()),
                   "Policy::act: action must hold output_dim values");
    const auto zero = [&](Status s) noexcept {
      std::fill(action.begin(), action.end(), Scalar(0));
      return s;
    };
    const bool convert = cfg_.abs_action;
    if (cfg_.temporal_agg) {
      const Status s = query(obs, w);
      if (!is_usable(s)) return zero(s);
      if (!convert) {
        const Status a = w.agg_->step(w.chunk_.data(), action.data());
        return a == Status::ok ? s : zero(a);
      }
      Status a = w.agg_->push(w.chunk_.data());
      if (a == Status::ok) a = w.agg_->current(w.mean_.data());
      if (a == Status::ok) a = to_output(w.mean_.data(), action.data());
      return a == Status::ok ? s : zero(a);
    }
    Status s = Status::ok;
    if (w.queue_->empty()) {
      s = query(obs, w);
      if (!is_usable(s)) return zero(s);
      if (const Status q = w.queue_->refill(w.chunk_.data(), chunk_size()); q != Status::ok)
        return zero(q);
    }
    if (!convert) {
      const Status p = w.queue_->pop(action.data());
      return p == Status::ok ? s : zero(p);
    }
    Status p = w.queue_->pop(w.row_.data());
    if (p == Status::ok) p = to_output(w.row_.data(), action.data());
    return p == Status::ok ? s : zero(p);
  }

  /// One network row [A_net] in the output representation [A_out], in T (double: the
  /// aggregated mean; Scalar: a chunk row): [pos 3 | 6-D → axis-angle | gripper], rounded to
  /// Scalar at the end. Without a rotation conversion, a copy.
  /// @return ok, non_finite_input or degenerate_rotation (out is zeros then).
  template <class T>
  [[nodiscard]] Status to_output(const T* row, Scalar* out) const noexcept {
    const Index A = action_dim(), Ao = output_dim();
    if (!cfg_.abs_action) {
      for (Index i = 0; i < A; ++i) out[i] = static_cast<Scalar>(row[i]);
      return Status::ok;
    }
    T aa[3];
    const Status s = rotation_6d_to_axis_angle(row + 3, aa);
    if (s != Status::ok) {
      std::fill_n(out, to_size(Ao), Scalar(0));
      return s;
    }
    for (Index i = 0; i < 3; ++i) out[i] = static_cast<Scalar>(row[i]);
    for (Index i = 0; i < 3; ++i) out[3 + i] = static_cast<Scalar>(aa[i]);
    for (Index i = 9; i < A; ++i) out[i - 3] = static_cast<Scalar>(row[i]);
    return Status::ok;
  }

 private:
  // Encodes and decodes one chunk into w.chunk_ (un-normalised; zeros when not usable).
  Status query(const Observation& obs, PolicyWorkspace<Scalar>& w) const noexcept {
    using Clock = std::chrono::steady_clock;
    const auto t0 = Clock::now();
    const std::size_t n = w.chunk_.size();
    const auto fail = [&](Status s) noexcept {
      std::fill(w.chunk_.begin(), w.chunk_.end(), Scalar(0));
      return s;
    };
    const Status se = encoder_.encode(obs, w.enc_);
    const auto t1 = Clock::now();
    if (!is_usable(se)) return fail(se);
    heads::HeadInputs<Scalar> in{w.enc_.perception().data(), w.enc_.lowdim().data(),
                                 w.enc_.task_token().data()};
    ThreadPool* pool = w.pool_.get();
    if (!w.noise_.empty()) {  // the heads that sample (Diffusion Policy) start from x_T
      if (!obs.noise.empty()) {
        if (obs.noise.size() != n) return fail(Status::observation_mismatch);
        for (std::size_t i = 0; i < n; ++i) w.noise_[i] = static_cast<Scalar>(obs.noise.data[i]);
      } else {
        w.rng_.fill(Span<Scalar>(w.noise_.data(), n));
      }
      in.noise = Span<const Scalar>(w.noise_.data(), n);
    }
    const Status sh = visit_head(
        [&](const auto& h) noexcept { return h.forward(in, w.chunk_norm_.data(), w.head_, pool); });
    if (sh != Status::ok) return fail(sh);
    if (const Status su = actions_.unnormalize(w.chunk_norm_.data(), w.chunk_.data());
        su != Status::ok)
      return fail(su);
    if (cfg_.eecf)
      if (const Status sp = to_world_frame(obs, w.chunk_.data()); sp != Status::ok) return fail(sp);
    if (w.time_) {
      const auto t2 = Clock::now();
      w.timings_.encode = std::chrono::duration<double, std::milli>(t1 - t0).count();
      w.timings_.head = std::chrono::duration<double, std::milli>(t2 - t1).count();
    }
    return se;
  }

  // eecf (configs.md §2.2, §2.3), in Scalar on every row of the un-normalised chunk, with
  // H = obs.hand_mat (T_world_hand): delta rows get p ← R_H·p only (their axis-angle and gripper
  // stay as they are, the authors' quirk); absolute rows get T ← H·[R(6-D), p; 0, 1], then p and
  // the first two rows of the rotation. missing_input without hand_mat, invalid_pose for a
  // non-rigid one, degenerate_rotation / non_finite_input from a row's 6-D.
  Status to_world_frame(const Observation& obs, Scalar* chunk) const noexcept {
    ADAPT3R_FP_CONTRACT_OFF_SCOPE
    if (obs.hand_mat.size() != 16) return Status::missing_input;
    if (!all_finite(obs.hand_mat)) return Status::invalid_pose;
    Scalar H[16];
    for (std::size_t i = 0; i < 16; ++i) H[i] = static_cast<Scalar>(obs.hand_mat[i]);
    if (RigidTransform<Scalar>::from_matrix(H).validate(Scalar(1e-3)) != Status::ok)
      return Status::invalid_pose;
    const Index A = action_dim();
    for (Index c = 0; c < chunk_size(); ++c) {
      Scalar* row = chunk + c * A;
      const Scalar p[3] = {row[0], row[1], row[2]};
      if (!cfg_.abs_action) {
        for (int i = 0; i < 3; ++i)
          row[i] = H[4 * i] * p[0] + H[4 * i + 1] * p[1] + H[4 * i + 2] * p[2];
        continue;
      }
      Scalar R[9];
      if (const Status s = rotation_6d_to_matrix(row + 3, R); s != Status::ok) return s;
      for (int i = 0; i < 3; ++i) {
        row[i] = H[4 * i] * p[0] + H[4 * i + 1] * p[1] + H[4 * i + 2] * p[2] + H[4 * i + 3];
        if (i == 2) break;  // the 6-D holds the first two rows of H·R
        for (int j = 0; j < 3; ++j)
          row[3 + 3 * i + j] = H[4 * i] * R[j] + H[4 * i + 1] * R[3 + j] + H[4 * i + 2] * R[6 + j];
      }
    }
    return Status::ok;
  }

  // Carves w's buffers out of its block, hands the pool to the encoder and starts an episode.
  Result<PolicyWorkspace<Scalar>> adopt(PolicyWorkspace<Scalar> w) const {
    BufferLayout layout(w.block_.memory());
    carve_workspace(w, layout, w.threads());
    reset(w);
    return w;
  }

  // The one layout of a PolicyWorkspace: measuring (workspace_size) or carving its block.
  void carve_workspace(PolicyWorkspace<Scalar>& w, BufferLayout& layout,
                       int threads) const noexcept {
    encoder_.carve_workspace(w.enc_, layout, threads, w.pool_.get());
    w.head_ =
        layout.take(visit_head([threads](const auto& h) { return h.workspace_size(threads); }));
    const auto n = to_size(chunk_size() * action_dim());
    w.chunk_norm_ = layout.take<Scalar>(n);
    w.chunk_ = layout.take<Scalar>(n);
    if (this->template head<heads::DiffusionPolicyHead<Scalar>>() != nullptr)
      w.noise_ = layout.take<Scalar>(n);
    w.agg_.emplace(chunk_size(), action_dim(), layout);
    w.queue_.emplace(action_horizon(), action_dim(), layout);
    if (cfg_.abs_action) {
      w.row_ = layout.take<Scalar>(to_size(action_dim()));
      w.mean_ = layout.take<double>(to_size(action_dim()));
    }
  }

  PolicyOptions opt_;
  encoder::Adapt3REncoder<Scalar> encoder_;
  AnyHead<Scalar> head_;
  PolicyConfig cfg_;
  ActionNormalizer<Scalar> actions_;
};

}  // namespace adapt3r::policy
