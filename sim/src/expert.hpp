// SPDX-License-Identifier: MIT
// The scripted expert of "lift the cube": above the cube, down, close, up — with randomness (a
// per-episode grasp offset and hover height, and Gaussian noise on every action) so the
// demonstrations cover the approach rather than one line. It reads the simulator's state (the
// cube's true position), as scripted experts do; the policy trained on its demonstrations sees
// only the cameras and proprioception.
#pragma once

#include <array>
#include <cmath>
#include <cstdint>
#include <random>

#include "lift_cube_env.hpp"

namespace adapt3r::sim {

class ScriptedExpert {
 public:
  explicit ScriptedExpert(std::uint64_t seed, double action_noise = 0.05)
      : rng_(seed), noise_(action_noise) {
    std::uniform_real_distribution<double> off(-0.006, 0.006), hover(0.07, 0.11);
    offset_ = {off(rng_), off(rng_)};
    hover_z_ = hover(rng_);
  }

  /// The action for the environment's current state.
  std::array<double, 4> act(const LiftCubeEnv& env) {
    const auto eef = env.eef_pos();
    const auto cube = env.cube_pos();
    const double gx = cube[0] + offset_[0], gy = cube[1] + offset_[1];
    const double xy_err = std::hypot(gx - eef[0], gy - eef[1]);
    std::array<double, 3> target{gx, gy, hover_z_};
    double grip = -1;
    switch (phase_) {
      case Phase::approach:
        if (xy_err < 0.008 && std::fabs(eef[2] - hover_z_) < 0.02) phase_ = Phase::descend;
        break;
      case Phase::descend:
        target[2] = cube[2] - 0.004;
        if (eef[2] < cube[2] + 0.006) phase_ = Phase::grasp;
        break;
      case Phase::grasp:
        target[2] = cube[2] - 0.004;
        grip = 1;
        if (++grasp_steps_ >= 6) phase_ = Phase::lift;
        break;
      case Phase::lift:
        target = {eef[0], eef[1], 0.2};
        grip = 1;
        break;
    }
    std::normal_distribution<double> n(0.0, noise_);
    std::array<double, 4> a{};
    for (std::size_t i = 0; i < 3; ++i) a[i] = clip((target[i] - eef[i]) / 0.05 * 1.5 + n(rng_));
    a[3] = grip;
    return a;
  }

 private:
  enum class Phase { approach, descend, grasp, lift };
  static double clip(double v) { return std::fmax(-1.0, std::fmin(1.0, v)); }

  std::mt19937_64 rng_;
  double noise_;
  std::array<double, 2> offset_{};
  double hover_z_ = 0.09;
  Phase phase_ = Phase::approach;
  int grasp_steps_ = 0;
};

}  // namespace adapt3r::sim
