// SPDX-License-Identifier: MIT
// Shared by the policy tests: in-memory demo policies (model/demo_model.hpp's values served by a
// recording WeightStore, no file) and the bundled sample observation; at reduced sizes
// (support/reduced.hpp) both at 32x32 with smaller heads.
#pragma once

#include <doctest/doctest.h>

#include <cstddef>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "adapt3r/model/demo_model.hpp"
#include "adapt3r/observation/observation.hpp"
#include "adapt3r/policy/policy.hpp"
#include "support/reduced.hpp"

namespace policy_test {

using namespace adapt3r;

inline void replace_once(std::string& c, const std::string& from, const std::string& to) {
  const auto at = c.find(from);
  REQUIRE_MESSAGE(at != std::string::npos, from);
  c.replace(at, from.size(), to);
}

/// demo_config(head) with `from` replaced by `to` (e.g. to switch temporal aggregation off). At
/// reduced sizes: 32x32 images, 64 of the 128 points, ACT with 2 + 2 layers and a 256-wide
/// feed-forward, BAKU with 2 layers, a Diffusion Policy UNet of 64/128/256 channels.
inline std::string edited_config(const std::string& head, const std::string& from = "",
                                 const std::string& to = "") {
  std::string c = model::demo_config(head);
  if (adapt3r::test::kReduced) {
    replace_once(c, "\"image_size\": [128, 128]", "\"image_size\": [32, 32]");
    replace_once(c, "\"num_points\": 512", "\"num_points\": 64");
    if (head == "act") {
      replace_once(c, "\"enc_layers\": 4", "\"enc_layers\": 2");
      replace_once(c, "\"dec_layers\": 7", "\"dec_layers\": 2");
      replace_once(c, "\"dim_feedforward\": 1024", "\"dim_feedforward\": 256");
    } else if (head == "baku") {
      replace_once(c, "\"n_layer\": 8", "\"n_layer\": 2");
    } else if (head == "diffusion_policy") {
      replace_once(c, "\"down_dims\": [256, 512, 1024]", "\"down_dims\": [64, 128, 256]");
    }
  }
  if (!from.empty()) replace_once(c, from, to);
  return c;
}

/// edited_config(head) as the authors' abs_rot6d configuration (configs.md §1): 10-d network rows
/// [pos 3, rotation_6d 6, gripper 1] converted to axis-angle, optionally without aggregation.
inline std::string abs_config(const std::string& head, bool temporal_agg = true) {
  std::string c = edited_config(head);
  replace_once(c, "\"action_dim\": 7", "\"action_dim\": 10");  // the head
  replace_once(
      c, "\"action_dim\": 7, \"temporal_agg\": true",
      std::string("\"action_dim\": 10, \"abs_action\": true, \"rot_rep\": \"rotation_6d\", "
                  "\"rot_rep_out\": \"axis_angle\", \"temporal_agg\": ") +
          (temporal_agg ? "true" : "false"));
  return c;
}

template <class Scalar>
policy::Policy<Scalar> demo_policy(const std::string& config,
                                   const policy::PolicyOptions& options = {}) {
  auto rec = model::WeightStore::recorder(
      config, [](std::string_view name, const std::vector<std::uint64_t>& shape, Span<float> out) {
        model::demo_values(name, shape, 1, out);
      });
  REQUIRE(rec.ok());
  auto p = policy::Policy<Scalar>::load(rec.value(), options);
  REQUIRE_MESSAGE(p.ok(), (p.ok() ? std::string() : p.error().what()));
  return std::move(p).value();
}

/// The bundled sample observation (128x128), or at reduced sizes the same scene at 32x32: every
/// fourth pixel of every fourth row, the intrinsics scaled to match (the reference's cx = W/2).
struct SampleObservation {
  LoadedObservation loaded;
  std::vector<std::uint8_t> rgb;
  std::vector<std::uint16_t> depth_mm;
  std::vector<float> intrinsics;
  Observation view;
};

inline SampleObservation sample_observation() {
  auto obs =
      load_observation(std::string(ADAPT3R_SOURCE_DIR) + "/data/sample/observation.safetensors",
                       ObservationSpec::libero());
  REQUIRE_MESSAGE(obs.ok(), (obs.ok() ? std::string() : obs.error().what()));
  SampleObservation s{std::move(obs).value(), {}, {}, {}, {}};
  s.view = s.loaded.view;
  if (!adapt3r::test::kReduced) return s;
  const Observation& full = s.loaded.view;
  constexpr std::size_t kStep = 4;
  const std::size_t C = full.n_cam, H = full.height / kStep, W = full.width / kStep;
  for (std::size_t c = 0; c < C; ++c)
    for (std::size_t y = 0; y < H; ++y)
      for (std::size_t x = 0; x < W; ++x) {
        const std::size_t src = (c * full.height + kStep * y) * full.width + kStep * x;
        s.depth_mm.push_back(full.depth_mm[src]);
        for (std::size_t k = 0; k < 3; ++k) s.rgb.push_back(full.rgb[3 * src + k]);
      }
  s.intrinsics.assign(full.intrinsics.begin(), full.intrinsics.end());
  for (std::size_t c = 0; c < C; ++c)
    for (const std::size_t k : {std::size_t{0}, std::size_t{2}, std::size_t{4}, std::size_t{5}})
      s.intrinsics[9 * c + k] /= static_cast<float>(kStep);  // fx, cx, fy, cy
  s.view.height = H;
  s.view.width = W;
  s.view.rgb = Span<const std::uint8_t>(s.rgb.data(), s.rgb.size());
  s.view.depth_mm = Span<const std::uint16_t>(s.depth_mm.data(), s.depth_mm.size());
  s.view.intrinsics = Span<const float>(s.intrinsics.data(), s.intrinsics.size());
  return s;
}

}  // namespace policy_test
