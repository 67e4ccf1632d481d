// SPDX-License-Identifier: MIT
// A policy in the loop: episodes of the simulated task driven by Policy::act exactly as a
// controller runs it (a new episode resets the workspace: aggregation history, action queue,
// noise stream), and the agentview camera moved around the table for the viewpoint experiment.
#pragma once

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include "adapt3r/policy/policy.hpp"
#include "episode.hpp"
#include "lift_cube_env.hpp"

namespace adapt3r::sim {

/// Moves MuJoCo camera `name` (a camera of the world body) by `azimuth_deg` around the world z
/// axis through the table centre and `height_m` up, then aims it at the table centre again
/// (the viewpoint changes of the paper's experiment). False if there is no such camera.
inline bool move_camera(mjModel* m, const char* name, double azimuth_deg, double height_m) {
  const int cam = mj_name2id(m, mjOBJ_CAMERA, name);
  if (cam < 0 || m->cam_bodyid[cam] != 0) return false;
  mjtNum* p = m->cam_pos + 3 * cam;
  const double a = azimuth_deg * M_PI / 180.0;
  const double x = p[0] * std::cos(a) - p[1] * std::sin(a);
  const double y = p[0] * std::sin(a) + p[1] * std::cos(a);
  p[0] = x, p[1] = y, p[2] += height_m;
  // Look-at: MuJoCo's camera looks along its -z with y up; z_cam = (p - target) / |.|,
  // x_cam = world z × z_cam normalised, y_cam = z_cam × x_cam.
  double z[3] = {p[0], p[1], p[2]};
  const double nz = std::sqrt(z[0] * z[0] + z[1] * z[1] + z[2] * z[2]);
  for (double& v : z) v /= nz;
  double xa[3] = {-z[1], z[0], 0.0};
  const double nx = std::hypot(xa[0], xa[1]);
  xa[0] /= nx, xa[1] /= nx;
  const double ya[3] = {z[1] * xa[2] - z[2] * xa[1], z[2] * xa[0] - z[0] * xa[2],
                        z[0] * xa[1] - z[1] * xa[0]};
  const mjtNum R[9] = {xa[0], ya[0], z[0], xa[1], ya[1], z[1], xa[2], ya[2], z[2]};
  mju_mat2Quat(m->cam_quat + 4 * cam, R);
  return true;
}

struct EvalResult {
  int episodes = 0, successes = 0, unstable = 0, unusable_steps = 0;
  std::vector<EpisodeStatus> outcome;  // one per episode, in seed order
  std::vector<double> latency_ms;      // one per act() call
  [[nodiscard]] double percentile(double q) const {
    if (latency_ms.empty()) return 0;
    std::vector<double> v = latency_ms;
    std::sort(v.begin(), v.end());
    return v[std::min(v.size() - 1, static_cast<std::size_t>(q * static_cast<double>(v.size())))];
  }
};

/// The environment's 4 action values from a policy action of A >= 4 values: the first three
/// (delta position) and the last (gripper); a LIBERO 7-D action's rotation part is ignored (the
/// hand does not turn).
inline std::array<double, 4> env_action(Span<const float> a) {
  return {a[0], a[1], a[2], a[a.size() - 1]};
}

/// Runs `episodes` episodes from seeds seed, seed + 1, ... through `policy` with workspace `w`.
/// `on_step(env, observation, workspace)` is called after each act, before the step (e.g. to
/// write video frames of what the policy saw).
template <class OnStep>
EvalResult evaluate(LiftCubeEnv& env, const policy::Policy<float>& policy,
                    policy::PolicyWorkspace<float>& w, int episodes, std::uint64_t seed,
                    OnStep&& on_step) {
  EvalResult r;
  std::vector<float> action(static_cast<std::size_t>(policy.output_dim()));
  for (int e = 0; e < episodes; ++e) {
    env.reset(seed + static_cast<std::uint64_t>(e));
    policy.reset(w);
    while (env.status() == EpisodeStatus::running) {
      const StepRecord s = snapshot(env);
      const ObservationBuffers b(s);
      const auto t0 = std::chrono::steady_clock::now();
      const Status st = policy.act(b.view(), w, Span<float>(action.data(), action.size()));
      r.latency_ms.push_back(
          std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
      if (!is_usable(st)) ++r.unusable_steps;  // act gave zeros: the hand holds still
      on_step(env, b.view(), w);
      env.step(env_action(Span<const float>(action.data(), action.size())));
    }
    ++r.episodes;
    r.outcome.push_back(env.status());
    r.successes += env.status() == EpisodeStatus::success;
    r.unstable += env.status() == EpisodeStatus::unstable;
  }
  return r;
}

}  // namespace adapt3r::sim
