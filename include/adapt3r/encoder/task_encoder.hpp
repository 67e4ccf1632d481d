// SPDX-License-Identifier: MIT
// TaskEncoder: the task/language embedding, Linear(512 → d) of a text feature or an Embedding row.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>

#include "adapt3r/compute/thread_pool.hpp"
#include "adapt3r/compute/workspace.hpp"
#include "adapt3r/config.hpp"
#include "adapt3r/core/finite.hpp"
#include "adapt3r/core/index.hpp"
#include "adapt3r/core/result.hpp"
#include "adapt3r/core/span.hpp"
#include "adapt3r/core/status.hpp"
#include "adapt3r/model/config_reader.hpp"
#include "adapt3r/model/torch_modules.hpp"
#include "adapt3r/model/weight_store.hpp"
#include "adapt3r/nn/embedding.hpp"
#include "adapt3r/nn/linear.hpp"

namespace adapt3r::encoder {

/// `shape_meta.task.type`: a precomputed text feature (LIBERO) or a task index (MimicGen).
enum class TaskInput { vector, onehot };

/// Architecture of the task encoder (`BaseEncoder.task_encoder`, encoder.md §8).
struct TaskEncoderConfig {
  TaskInput type = TaskInput::vector;
  std::ptrdiff_t input_dim = 512;  ///< vector: width of the text feature (task.dim)
  std::ptrdiff_t n_tasks = 0;      ///< onehot: rows of the Embedding (task.n_tasks)
  std::ptrdiff_t embed_dim = 256;  ///< lang_embed_dim (the token the heads use)

  /// Reads `task` and `lang_embed_dim` from the `encoder` object of adapt3r.config.
  [[nodiscard]] static Result<TaskEncoderConfig> read(const model::ConfigReader& encoder) {
    TaskEncoderConfig c;
    ADAPT3R_TRY(auto d, encoder.integer("lang_embed_dim", 1, 1 << 16));
    c.embed_dim = static_cast<std::ptrdiff_t>(d);
    ADAPT3R_TRY(auto task, encoder.object("task"));
    ADAPT3R_TRY(auto type, task.choice("type", {"vector", "onehot"}));
    if (type == "vector") {
      ADAPT3R_TRY(auto dim, task.integer("dim", 1, 1 << 16));
      c.input_dim = static_cast<std::ptrdiff_t>(dim);
    } else {
      c.type = TaskInput::onehot;
      ADAPT3R_TRY(auto n, task.integer("n_tasks", 1, 1 << 24));
      c.n_tasks = static_cast<std::ptrdiff_t>(n);
    }
    return c;
  }
};

/// The task token: `type == vector`: t = W·task_emb + b (nn.Linear(task.dim, lang_embed_dim));
/// `type == onehot`: t = weight[task_id] (nn.Embedding(n_tasks, lang_embed_dim)). The heads use
/// t directly; the encoder also feeds it through LangProj for its per-point features.
///
/// Thread-safety: immutable after load(); forward() is const, one workspace per thread.
template <class Scalar>
class TaskEncoder {
 public:
  using Index = std::ptrdiff_t;

  TaskEncoder() = default;

  /// Loads `<prefix>weight` (and `.bias` for the Linear).
  [[nodiscard]] static Result<TaskEncoder> load(
      model::WeightStore& ws, const TaskEncoderConfig& cfg,
      const std::string& prefix = "encoder.task_encoder.") {
    TaskEncoder t;
    t.cfg_ = cfg;
    if (cfg.type == TaskInput::vector) {
      ADAPT3R_TRY(t.linear_, model::load_linear<Scalar>(ws, prefix, cfg.input_dim, cfg.embed_dim));
    } else {
      ADAPT3R_TRY(auto w, ws.load_vector<Scalar>(prefix + "weight",
                                                 model::tensor_shape(cfg.n_tasks, cfg.embed_dim)));
      ADAPT3R_TRY(t.table_, nn::Embedding<Scalar>::create(Span<const Scalar>(w.data(), w.size()),
                                                          cfg.n_tasks, cfg.embed_dim));
    }
    return t;
  }

  [[nodiscard]] const TaskEncoderConfig& config() const noexcept { return cfg_; }

  /// Returns the workspace forward() needs (vector type; the Embedding needs none).
  [[nodiscard]] WorkspaceSize workspace_size(int threads = 1) const noexcept {
    WorkspaceSize s;
    if (cfg_.type == TaskInput::vector) s.add<Scalar>(linear_.scratch_count(1, threads));
    return s;
  }

  /// out [embed_dim] = Linear(task_emb [input_dim]).
  /// @return ok; invalid_argument (out zeros) if the model takes a task id instead;
  ///         non_finite_input (out zeros) if NaN/inf in task_emb reached out. No allocation.
  [[nodiscard]] Status forward(const Scalar* task_emb, Scalar* out, Span<std::byte> workspace,
                               ThreadPool* pool = nullptr) const noexcept {
    const auto d = to_size(cfg_.embed_dim);
    if (cfg_.type != TaskInput::vector) {
      for (std::size_t i = 0; i < d; ++i) out[i] = Scalar(0);
      return Status::invalid_argument;
    }
    const int threads = pool ? pool->threads() : 1;
    ADAPT3R_ASSERT(workspace.size() >= workspace_size(threads).bytes(),
                   "TaskEncoder::forward: workspace too small");
    Arena arena(workspace);
    const Span<Scalar> scratch = arena.allocate<Scalar>(linear_.scratch_count(1, threads));
    linear_.forward(task_emb, 1, out, scratch, pool);
    return finite_or_zero(out, d) ? Status::ok : Status::non_finite_input;
  }

  /// out [embed_dim] = Embedding row `task_id`.
  /// @return ok; task_id_out_of_range (out zeros; PyTorch raises) for an id outside [0, n_tasks);
  ///         invalid_argument (out zeros) if the model takes a text feature instead.
  [[nodiscard]] Status forward(std::int64_t task_id, Scalar* out) const noexcept {
    const auto d = to_size(cfg_.embed_dim);
    if (cfg_.type != TaskInput::onehot) {
      for (std::size_t i = 0; i < d; ++i) out[i] = Scalar(0);
      return Status::invalid_argument;
    }
    const Status s = table_.forward(Span<const std::int64_t>(&task_id, 1), Span<Scalar>(out, d));
    return s == Status::index_out_of_range ? Status::task_id_out_of_range : s;
  }

 private:
  TaskEncoderConfig cfg_;
  nn::Linear<Scalar> linear_;
  nn::Embedding<Scalar> table_;
};

}  // namespace adapt3r::encoder
