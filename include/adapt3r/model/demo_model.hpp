// SPDX-License-Identifier: MIT
// Demo models: UNTRAINED, deterministic random weights for any configuration, written as a
// regular adapt3r model file, so the pipeline can be run and timed without a checkpoint or Python.
#pragma once

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "adapt3r/core/index.hpp"
#include "adapt3r/core/result.hpp"
#include "adapt3r/core/span.hpp"
#include "adapt3r/io/safetensors_writer.hpp"
#include "adapt3r/model/weight_store.hpp"

namespace adapt3r::model {

/// Metadata key that marks a demo model (value: a sentence saying it is untrained).
inline constexpr const char* kDemoKey = "adapt3r.demo";

/// The `adapt3r.config` of a LIBERO-style demo policy (2 cameras 128×128, the released encoder
/// defaults) with head `head` ∈ {"act", "baku", "diffusion_policy"} at the paper's chunk sizes
/// (ACT 10, BAKU 15, DP 8). Its crop box suits data/sample/observation.safetensors.
[[nodiscard]] inline std::string demo_config(std::string_view head) {
  std::string h, normalizer;
  const std::string limits =
      R"({"mode": "limits", "keys": ["actions", "robot0_eef_pos", "robot0_gripper_qpos"],)"
      R"( "output_min": -1.0, "output_max": 1.0})";
  std::string lowdim_out = "256", chunk;
  if (head == "baku") {
    chunk = "15";
    h = R"({"type": "baku", "chunk_size": 15, "action_dim": 7, "embed_dim": 256, "hidden_dim": 256,)"
        R"( "head_hidden_size": 256, "n_layer": 8, "n_head": 4, "block_size": 65, "head_num_layers": 2})";
    normalizer = R"({"mode": "identity", "keys": []})";
  } else if (head == "diffusion_policy") {
    chunk = "8";
    lowdim_out = "128";
    h = R"({"type": "diffusion_policy", "chunk_size": 8, "action_dim": 7, "embed_dim": 256, "lowdim_embed_dim": 128,)"
        R"( "down_dims": [256, 512, 1024], "kernel_size": 3, "n_groups": 8, "diffusion_step_embed_dim": 256,)"
        R"( "global_cond_dim": 512, "num_inference_steps": 10, "num_train_timesteps": 100,)"
        R"( "beta_schedule": "squaredcos_cap_v2", "beta_start": 0.0001, "beta_end": 0.02, "clip_sample": true,)"
        R"( "clip_sample_range": 1.0, "set_alpha_to_one": true, "steps_offset": 0, "prediction_type": "epsilon",)"
        R"( "timestep_spacing": "leading", "eta": 0.0})";
    normalizer = limits;
  } else {
    chunk = "10";
    h = R"({"type": "act", "chunk_size": 10, "action_dim": 7, "embed_dim": 256, "n_heads": 8, "enc_layers": 4,)"
        R"( "dec_layers": 7, "dim_feedforward": 1024, "pre_norm": false, "latent_dim": 32})";
    normalizer = limits;
  }
  return std::string(
             "{\"source\": \"adapt3r demo (untrained)\", \"weights\": \"raw\", \"head\": ") +
         h +
         R"(, "encoder": {"type": "adapt3r", "backbone_type": "clip", "clip_model": "RN50", "hidden_dim": 60,)"
         R"( "num_points": 512, "downsample_mode": "feat", "do_crop": true, "tight_crop": true, "do_hand_crop": true,)"
         R"( "hand_frame": true, "xyz_proj_type": "nerf", "do_image": true, "do_lang": true, "do_pos": true,)"
         R"( "do_rgb": false, "cameras": [{"name": "agentview", "rgb_key": "agentview_image",)"
         R"( "depth_key": "agentview_depth"}, {"name": "robot0_eye_in_hand", "rgb_key": "robot0_eye_in_hand_image",)"
         R"( "depth_key": "robot0_eye_in_hand_depth"}], "image_size": [128, 128],)"
         R"( "lowdim": [{"key": "robot0_eef_pos", "dim": 3}, {"key": "robot0_gripper_qpos", "dim": 2}],)"
         R"( "task": {"type": "vector", "dim": 512}, "lang_embed_dim": 256,)"
         R"( "extractor": {"hidden_dim": 256, "num_heads": 4, "use_layernorm": false, "final_norm": "none",)"
         R"( "out_channels": 256}, "lowdim_encoder": {"num_layers": 1, "output_size": )" +
         lowdim_out +
         R"(}, "task_suite_name": "libero", "task_benchmark_name": "libero_90", "boundary_rows": 90},)"
         R"( "normalizer": )" +
         normalizer + R"(, "policy": {"chunk_size": )" + chunk +
         R"(, "action_dim": 7, "temporal_agg": true, "action_horizon": 8, "frame_stack": 1}})";
}

namespace detail {
inline std::uint64_t splitmix64(std::uint64_t& state) noexcept {
  std::uint64_t z = (state += 0x9E3779B97F4A7C15ull);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}
inline bool ends_with(std::string_view s, std::string_view tail) noexcept {
  return s.size() >= tail.size() && s.substr(s.size() - tail.size()) == tail;
}
}  // namespace detail

/// Fills `out` (the tensor `name` of `shape`) with the demo value rule: deterministic in (seed,
/// name); BatchNorm/LayerNorm scales near 1 and variances in [0.5, 1.5]; weights uniform with
/// variance 1/fan_in; the crop boxes and normalizer limits set to values that suit the sample.
inline void demo_values(std::string_view name, const std::vector<std::uint64_t>& shape,
                        std::uint64_t seed, Span<float> out) {
  std::uint64_t state = seed ^ 0xcbf29ce484222325ull;
  for (char ch : name) state = (state ^ static_cast<unsigned char>(ch)) * 0x100000001b3ull;
  const auto uniform = [&](double lo, double hi) {
    const double u = static_cast<double>(detail::splitmix64(state) >> 11) * 0x1.0p-53;
    return static_cast<float>(lo + (hi - lo) * u);
  };
  std::uint64_t fan_in = 1;
  for (std::size_t i = 1; i < shape.size(); ++i) fan_in *= shape[i];
  const double a = std::sqrt(3.0 / static_cast<double>(fan_in == 0 ? 1 : fan_in));
  using detail::ends_with;
  if (name == "encoder.boundaries") {
    for (std::size_t i = 0; i + 6 <= out.size(); i += 6) {
      const float box[6] = {-0.5f, -0.6f, 0.0f, 0.5f, 0.6f, 2.0f};
      for (std::size_t k = 0; k < 6; ++k) out[i + k] = box[k];
    }
  } else if (name == "encoder.hand_frame_boundaries") {
    const float box[6] = {-1, -1, 0, 1, 1, 1};
    for (std::size_t k = 0; k < 6 && k < out.size(); ++k) out[k] = box[k];
  } else if (name.substr(0, 11) == "normalizer.") {
    const bool is_min = ends_with(name, ".min");
    for (float& v : out) v = is_min ? uniform(-1.5, -0.5) : uniform(0.5, 1.5);
  } else if (shape.size() == 4 && ends_with(name, ".attn.bias")) {
    // GPT causal-mask buffers [1, 1, T, T]: the lower triangle of ones, as registered.
    const std::size_t T = to_size(shape[3]);
    for (std::size_t i = 0; i < out.size(); ++i) out[i] = (i % T) <= (i / T % T) ? 1.0f : 0.0f;
  } else if (ends_with(name, "running_var")) {
    for (float& v : out) v = uniform(0.5, 1.5);
  } else if (ends_with(name, "running_mean") || (shape.size() == 1 && ends_with(name, "bias"))) {
    for (float& v : out) v = uniform(-0.05, 0.05);
  } else if (shape.size() == 1 && ends_with(name, "weight")) {
    for (float& v : out) v = uniform(0.8, 1.2);
  } else {
    for (float& v : out) v = uniform(-a, a);
  }
}

/// A demo model file for `config_json`, as bytes in memory: `load_model(WeightStore&)` (which must
/// return VoidResult) is run on a recording store that serves demo_values(seed) for every tensor
/// the configuration asks for; those tensors are serialised with the format's metadata plus
/// `adapt3r.demo`. The result loads like any exported checkpoint. Not a hot path.
template <class LoadModel>
[[nodiscard]] Result<std::vector<std::byte>> demo_model_bytes(const std::string& config_json,
                                                              std::uint64_t seed,
                                                              LoadModel&& load_model) {
  ADAPT3R_TRY(auto rec, WeightStore::recorder(
                            config_json,
                            [seed](std::string_view name, const std::vector<std::uint64_t>& shape,
                                   Span<float> out) { demo_values(name, shape, seed, out); }));
  ADAPT3R_RETURN_IF_ERROR(load_model(rec));
  io::SafetensorsWriter writer;
  for (const auto& [name, shape] : rec.recorded())
    ADAPT3R_RETURN_IF_ERROR(writer.add<float>(name, shape, rec.recorded_values(name)));
  for (const auto& [key, value] :
       {std::pair<std::string, std::string>{kFormatVersionKey, std::to_string(kFormatVersion)},
        {kConfigKey, config_json},
        {kDemoKey, "UNTRAINED demo weights (deterministic random values, seed " +
                       std::to_string(seed) +
                       "): for running and timing the pipeline only; its actions mean nothing"}})
    ADAPT3R_RETURN_IF_ERROR(writer.set_metadata(key, value));
  return writer.serialize();
}

/// demo_model_bytes written to `path`.
template <class LoadModel>
[[nodiscard]] VoidResult write_demo_model(const std::string& path, const std::string& config_json,
                                          std::uint64_t seed, LoadModel&& load_model) {
  ADAPT3R_TRY(const std::vector<std::byte> bytes,
              demo_model_bytes(config_json, seed, std::forward<LoadModel>(load_model)));
  return io::write_bytes(path, Span<const std::byte>(bytes.data(), bytes.size()));
}

}  // namespace adapt3r::model
