// SPDX-License-Identifier: MIT
// DDIM sampler (diffusers 0.30 DDIMScheduler semantics, eta = 0) with its tables in PyTorch's float32.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <string>
#include <vector>

#include "adapt3r/config.hpp"
#include "adapt3r/core/finite.hpp"
#include "adapt3r/core/index.hpp"
#include "adapt3r/core/result.hpp"
#include "adapt3r/core/span.hpp"
#include "adapt3r/model/config_reader.hpp"

namespace adapt3r::heads {

/// The scheduler settings a Diffusion Policy checkpoint records (adapt3r.config "head",
/// docs/model_format.md §3.3). Defaults are the authors' configuration (heads.md §4.4).
struct DdimConfig {
  int num_train_timesteps = 100;
  int num_inference_steps = 10;
  bool clip_sample = true;
  double clip_sample_range = 1.0;
  bool set_alpha_to_one = true;
  int steps_offset = 0;

  /// Upper bounds of num_train_timesteps and num_inference_steps. The scheduler's tables, the DP
  /// workspace and the denoising time grow with them, and load builds the scheduler before it reads
  /// a tensor, so a few-hundred-byte file must not claim millions (the authors: 100 and 10;
  /// diffusers' default: 1000 training steps).
  static constexpr int kMaxTrainTimesteps = 1 << 14;
  static constexpr int kMaxInferenceSteps = 1 << 10;

  /// Reads and validates the scheduler fields of the "head" object. Only what the runtime
  /// implements is accepted: beta_schedule "squaredcos_cap_v2", prediction_type "epsilon",
  /// timestep_spacing "leading", eta 0; anything else is an `unsupported` error naming the field.
  [[nodiscard]] static Result<DdimConfig> read(const model::ConfigReader& head) {
    DdimConfig c;
    ADAPT3R_TRY(auto n_train, head.integer("num_train_timesteps", 1, kMaxTrainTimesteps));
    ADAPT3R_TRY(auto n_inf, head.integer("num_inference_steps", 1, kMaxInferenceSteps));
    c.num_train_timesteps = static_cast<int>(n_train);
    c.num_inference_steps = static_cast<int>(n_inf);
    if (c.num_inference_steps > c.num_train_timesteps)
      return head.invalid("num_inference_steps", "must not exceed num_train_timesteps");
    auto unsupported = [&](const char* key, const std::string& value, const char* supported) {
      return head.unsupported(
          key,
          "= " + value + " is not implemented by the DDIM sampler (supported: " + supported + ")");
    };
    ADAPT3R_TRY(auto schedule, head.string("beta_schedule"));
    if (schedule != "squaredcos_cap_v2")
      return unsupported("beta_schedule", schedule, "squaredcos_cap_v2");
    ADAPT3R_TRY(auto prediction, head.string("prediction_type"));
    if (prediction != "epsilon") return unsupported("prediction_type", prediction, "epsilon");
    ADAPT3R_TRY(auto spacing, head.string("timestep_spacing"));
    if (spacing != "leading") return unsupported("timestep_spacing", spacing, "leading");
    if (head.has("eta")) {
      ADAPT3R_TRY(auto eta, head.number("eta"));
      if (eta != 0.0) return unsupported("eta", std::to_string(eta), "0");
    }
    ADAPT3R_TRY(c.clip_sample, head.boolean("clip_sample"));
    ADAPT3R_TRY(auto range, head.number("clip_sample_range"));
    // The step clamps in float32, as the reference does: the range must be a positive float.
    if (!(range > 0.0) || !(range <= static_cast<double>(std::numeric_limits<float>::max())))
      return head.invalid(
          "clip_sample_range",
          "must be positive and at most the largest float32, got " + exact_text(range));
    c.clip_sample_range = range;
    ADAPT3R_TRY(c.set_alpha_to_one, head.boolean("set_alpha_to_one"));
    ADAPT3R_TRY(auto offset, head.integer_or("steps_offset", 0, 0, 1 << 20));
    c.steps_offset = static_cast<int>(offset);
    return c;
  }
};

/// The DDIM update of diffusers 0.30 at eta = 0 with epsilon prediction:
///   x0 = (x − √(1−ᾱ_t)·ε) / √ᾱ_t,  x0 ← clamp(x0, ±r) if clip_sample,  x ← √ᾱ_prev·x0 + √(1−ᾱ_prev)·ε.
///
/// Tables follow PyTorch's float32 arithmetic so that a step is bit-exact with the reference
/// given the same ε: β_i = min(1 − ᾱ((i+1)/n)/ᾱ(i/n), 0.999) with ᾱ(s) = cos(((s+0.008)/1.008)·π/2)²
/// in double, rounded to float; α = 1 − β in float; ᾱcum = cumprod(α) accumulated in double and
/// rounded per entry (torch's CPU cumprod); the square roots and 1 − ᾱ in float. For
/// Scalar = double the same float32 table values are used (they are what the reference holds).
/// Timesteps ("leading"): t_j = (n_inf − 1 − j)·(n_train / n_inf) + steps_offset.
template <class Scalar>
class DdimScheduler {
 public:
  DdimScheduler() = default;

  [[nodiscard]] static Result<DdimScheduler> create(const DdimConfig& c) {
    if (c.num_train_timesteps < 1 || c.num_train_timesteps > DdimConfig::kMaxTrainTimesteps ||
        c.num_inference_steps < 1 || c.num_inference_steps > DdimConfig::kMaxInferenceSteps ||
        c.num_inference_steps > c.num_train_timesteps || c.steps_offset < 0 ||
        !(c.clip_sample_range > 0.0) ||
        !(c.clip_sample_range <= static_cast<double>(std::numeric_limits<float>::max())))
      return make_error(ErrorCode::invalid_config, "DdimScheduler: invalid settings");
    const int n = c.num_train_timesteps;
    const int ratio = n / c.num_inference_steps;
    if ((c.num_inference_steps - 1) * ratio + c.steps_offset >= n)
      return make_error(ErrorCode::invalid_config,
                        "DdimScheduler: steps_offset puts a timestep past num_train_timesteps");
    DdimScheduler s;
    s.cfg_ = c;
    s.alphas_cumprod_.resize(to_size(n));
    const double pi = 3.14159265358979323846;
    auto abar = [pi](double t) {
      const double v = std::cos((t + 0.008) / 1.008 * pi / 2);
      return v * v;
    };
    double acc = 1.0;
    for (int i = 0; i < n; ++i) {
      const double t1 = static_cast<double>(i) / n, t2 = static_cast<double>(i + 1) / n;
      const auto beta = static_cast<float>(std::min(1 - abar(t2) / abar(t1), 0.999));
      const float alpha = 1.0f - beta;
      acc *= static_cast<double>(alpha);
      s.alphas_cumprod_[to_size(i)] = static_cast<float>(acc);
    }
    s.final_alpha_cumprod_ = c.set_alpha_to_one ? 1.0f : s.alphas_cumprod_[0];
    for (int j = 0; j < c.num_inference_steps; ++j) {
      const int t = (c.num_inference_steps - 1 - j) * ratio + c.steps_offset;
      const int prev = t - ratio;
      const float ab = s.alphas_cumprod_[to_size(t)];
      const float ab_prev = prev >= 0 ? s.alphas_cumprod_[to_size(prev)] : s.final_alpha_cumprod_;
      Coefficients k;
      k.sqrt_one_minus_ab = static_cast<Scalar>(std::sqrt(1.0f - ab));
      k.sqrt_ab = static_cast<Scalar>(std::sqrt(ab));
      k.sqrt_ab_prev = static_cast<Scalar>(std::sqrt(ab_prev));
      k.sqrt_one_minus_ab_prev = static_cast<Scalar>(std::sqrt(1.0f - ab_prev - 0.0f));
      s.timesteps_.push_back(t);
      s.coef_.push_back(k);
    }
    return s;
  }

  [[nodiscard]] const DdimConfig& config() const noexcept { return cfg_; }
  /// The timesteps in sampling order (90, 80, …, 0 at the authors' configuration).
  [[nodiscard]] Span<const int> timesteps() const noexcept {
    return {timesteps_.data(), timesteps_.size()};
  }
  [[nodiscard]] int num_steps() const noexcept { return static_cast<int>(timesteps_.size()); }
  /// ᾱ_t for t in [0, num_train_timesteps) (float32, as the reference stores it).
  [[nodiscard]] float alpha_cumprod(int t) const noexcept {
    ADAPT3R_ASSERT(t >= 0 && t < cfg_.num_train_timesteps,
                   "DdimScheduler::alpha_cumprod: t out of range");
    return alphas_cumprod_[to_size(t)];
  }

  /// One update in place: x [n] ← step(ε [n], step index j, x). Bit-exact with the reference's
  /// float32 tensor arithmetic (products, then the sum; a division, not a reciprocal).
  ADAPT3R_NO_FP_CONTRACT void step(int j, const Scalar* eps, Scalar* x,
                                   std::size_t n) const noexcept {
    ADAPT3R_FP_CONTRACT_OFF_SCOPE
    ADAPT3R_ASSERT(j >= 0 && j < num_steps(), "DdimScheduler::step: step index out of range");
    const Coefficients& k = coef_[to_size(j)];
    const auto r = static_cast<Scalar>(static_cast<float>(cfg_.clip_sample_range));
    for (std::size_t i = 0; i < n; ++i) {
      const Scalar s = k.sqrt_one_minus_ab * eps[i];
      Scalar x0 = (x[i] - s) / k.sqrt_ab;
      if (cfg_.clip_sample) x0 = std::min(std::max(x0, -r), r);
      const Scalar a = k.sqrt_ab_prev * x0;
      const Scalar b = k.sqrt_one_minus_ab_prev * eps[i];
      x[i] = a + b;
    }
  }

 private:
  struct Coefficients {
    Scalar sqrt_one_minus_ab{}, sqrt_ab{}, sqrt_ab_prev{}, sqrt_one_minus_ab_prev{};
  };
  DdimConfig cfg_;
  std::vector<float> alphas_cumprod_;
  float final_alpha_cumprod_ = 1.0f;
  std::vector<int> timesteps_;
  std::vector<Coefficients> coef_;
};

}  // namespace adapt3r::heads
