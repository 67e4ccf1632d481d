// SPDX-License-Identifier: MIT
// One scripted episode recorded step by step, and one simulator state as an observation of the
// format adapt3r-run and Policy read (the authors' LIBERO conventions: docs/sim.md).
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "adapt3r/io/safetensors_writer.hpp"
#include "adapt3r/observation/observation.hpp"
#include "demo_recorder.hpp"
#include "expert.hpp"
#include "lift_cube_env.hpp"

namespace adapt3r::sim {

/// What the cameras and proprioception show now (the action is filled by the caller).
inline StepRecord snapshot(const LiftCubeEnv& env) {
  StepRecord s;
  env.render(s.agentview, s.eye_in_hand);
  s.eef_pos = env.eef_pos();
  s.gripper_qpos = env.gripper_qpos();
  s.T_world_hand = env.T_world_hand();
  const mjModel* m = env.model();
  const mjData* d = env.data();
  s.state.assign(d->qpos, d->qpos + m->nq);
  s.state.insert(s.state.end(), d->qvel, d->qvel + m->nv);
  return s;
}

/// Runs the scripted expert from reset(seed) until the episode ends; records every step.
inline EpisodeStatus record_expert_episode(LiftCubeEnv& env, std::uint64_t seed,
                                           std::vector<StepRecord>& steps) {
  steps.clear();
  env.reset(seed);
  ScriptedExpert expert(seed ^ 0x9E3779B97F4A7C15ull);
  while (env.status() == EpisodeStatus::running) {
    StepRecord s = snapshot(env);
    s.action = expert.act(env);
    steps.push_back(std::move(s));
    env.step(steps.back().action);
  }
  return env.status();
}

/// The observation tensors of one step, owned: rgb [2, H, W, 3] (agentview, then
/// robot0_eye_in_hand), depth uint16 mm [2, H, W], intrinsics [2, 3, 3], extrinsics
/// (T_world_camera) [2, 4, 4], hand_mat_inv [4, 4], robot0_eef_pos [3], robot0_gripper_qpos [2],
/// task_id 0, and task_emb: 512 zeros (one task; the LIBERO-shaped models need the vector).
struct ObservationBuffers {
  std::size_t size = 0;
  std::vector<std::uint8_t> rgb;
  std::vector<std::uint16_t> depth_mm;
  std::vector<float> K, E, hand_inv, eef, grip, task_emb = std::vector<float>(512, 0.0f);

  explicit ObservationBuffers(const StepRecord& s)
      : size(static_cast<std::size_t>(s.agentview.height)) {
    for (const CameraFrame* f : {&s.agentview, &s.eye_in_hand}) {
      rgb.insert(rgb.end(), f->rgb.begin(), f->rgb.end());
      for (float d : f->depth_m) depth_mm.push_back(depth_to_mm(d));
      K.insert(K.end(), f->K.begin(), f->K.end());
      E.insert(E.end(), f->T_world_camera.begin(), f->T_world_camera.end());
    }
    for (double v : rigid_inverse(s.T_world_hand)) hand_inv.push_back(static_cast<float>(v));
    for (double v : s.eef_pos) eef.push_back(static_cast<float>(v));
    for (double v : s.gripper_qpos) grip.push_back(static_cast<float>(v));
  }

  /// Views of the buffers (valid while this object lives).
  [[nodiscard]] Observation view() const {
    Observation o;
    o.n_cam = 2;
    o.height = o.width = size;
    o.rgb = Span<const std::uint8_t>(rgb.data(), rgb.size());
    o.depth_format = DepthFormat::u16_millimetres;
    o.depth_mm = Span<const std::uint16_t>(depth_mm.data(), depth_mm.size());
    o.intrinsics = Span<const float>(K.data(), K.size());
    o.extrinsics = Span<const float>(E.data(), E.size());
    o.hand_mat_inv = Span<const float>(hand_inv.data(), hand_inv.size());
    o.proprio[0] = {"robot0_eef_pos", Span<const float>(eef.data(), eef.size())};
    o.proprio[1] = {"robot0_gripper_qpos", Span<const float>(grip.data(), grip.size())};
    o.n_proprio = 2;
    o.task_emb = Span<const float>(task_emb.data(), task_emb.size());
    return o;
  }
};

/// Writes the observation file of step `s` (what `adapt3r-sim obs` writes).
inline VoidResult write_observation(const std::string& path, const StepRecord& s) {
  const ObservationBuffers b(s);
  io::SafetensorsWriter w;
  ADAPT3R_RETURN_IF_ERROR(add_observation(w, b.view()));
  ADAPT3R_RETURN_IF_ERROR(w.set_metadata("description", "adapt3r-sim lift_cube observation"));
  return w.write_file(path);
}

}  // namespace adapt3r::sim
