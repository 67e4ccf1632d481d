// SPDX-License-Identifier: MIT
// PolicyConfig: the `policy` object of adapt3r.config (docs/model_format.md §3.5).
#pragma once

#include <cstddef>
#include <string>

#include "adapt3r/core/result.hpp"
#include "adapt3r/model/config_reader.hpp"

namespace adapt3r::policy {

/// What the network's action rows are converted to before the environment gets them
/// (configs.md §1): nothing (delta actions), or with abs_action the rows
/// [pos 3 | rotation_6d 6 | gripper] become [pos 3 | axis-angle 3 | gripper].
enum class ActionRotation { none, rotation_6d_to_axis_angle };

/// How ChunkPolicy.get_action runs the head (heads.md §1): the chunk shape, and either temporal
/// aggregation (the default: query every step) or a queue of action_horizon actions per query;
/// and the final conversion of absolute actions.
struct PolicyConfig {
  std::ptrdiff_t chunk_size = 1, action_dim = 7;  ///< action_dim: the network's width A_net
  bool temporal_agg = true;
  std::ptrdiff_t action_horizon = 8;  ///< in [1, chunk_size]; used only without temporal_agg
  bool abs_action = false;
  ActionRotation rotation = ActionRotation::none;
  /// The network predicts in the hand frame: each un-normalised row goes to the world frame with
  /// the observation's hand_mat before aggregation (configs.md §2).
  bool eecf = false;

  /// A_out: the width of what act() returns (A_net − 3 when a 6-D rotation becomes axis-angle).
  [[nodiscard]] std::ptrdiff_t output_dim() const noexcept {
    return rotation == ActionRotation::none ? action_dim : action_dim - 3;
  }

  [[nodiscard]] static Result<PolicyConfig> read(const model::ConfigReader& root) {
    ADAPT3R_TRY(auto pol, root.object("policy"));
    const model::ConfigReader& p = pol;
    PolicyConfig c;
    ADAPT3R_TRY(auto chunk, p.integer("chunk_size", 1, 1 << 16));
    ADAPT3R_TRY(auto adim, p.integer("action_dim", 1, 1 << 12));
    c.chunk_size = static_cast<std::ptrdiff_t>(chunk);
    c.action_dim = static_cast<std::ptrdiff_t>(adim);
    ADAPT3R_TRY(auto agg, p.boolean_or("temporal_agg", true));
    ADAPT3R_TRY(auto horizon, p.integer_or("action_horizon", 8, 1, c.chunk_size));
    c.temporal_agg = agg;
    c.action_horizon = static_cast<std::ptrdiff_t>(horizon);
    ADAPT3R_TRY(c.abs_action, p.boolean_or("abs_action", false));
    ADAPT3R_TRY(c.eecf, p.boolean_or("eecf", false));
    if (p.json().find("rot_rep") != nullptr || c.abs_action) {
      ADAPT3R_TRY(auto rep, p.choice("rot_rep", {"rotation_6d", "axis_angle"}));
      ADAPT3R_TRY(auto out, p.choice("rot_rep_out", {"axis_angle"}));
      (void)out;
      if (rep == "rotation_6d") {
        // [pos 3 | 6-D | gripper >= 1]: the unimanual layout (configs.md §1.1).
        if (c.action_dim < 10)
          return p.invalid("action_dim",
                           "must be at least 10 with rot_rep rotation_6d ([pos 3, "
                           "rotation 6, gripper]), got " +
                               std::to_string(c.action_dim));
        c.rotation = ActionRotation::rotation_6d_to_axis_angle;
      }
    }
    return c;
  }
};

}  // namespace adapt3r::policy
