// SPDX-License-Identifier: MIT
// PolicyConfig: the `policy` object of adapt3r.config (docs/model_format.md §3.5).
#pragma once

#include <cstddef>
#include <string>

#include "adapt3r/core/result.hpp"
#include "adapt3r/model/config_reader.hpp"

namespace adapt3r::policy {

/// How ChunkPolicy.get_action runs the head (heads.md §1): the chunk shape, and either temporal
/// aggregation (the default: query every step) or a queue of action_horizon actions per query;
/// and the final conversion of absolute actions.
struct PolicyConfig {
  std::ptrdiff_t chunk_size = 1, action_dim = 7;  ///< action_dim: the network's width A_net
  bool temporal_agg = true;
  std::ptrdiff_t action_horizon = 8;  ///< in [1, chunk_size]; used only without temporal_agg
  /// Absolute actions: the network's rows are [pos 3 | rotation_6d 6 | gripper] and become
  /// [pos 3 | axis-angle 3 | gripper] before the environment gets them (configs.md §1); delta
  /// actions are passed as they are.
  bool abs_action = false;
  /// The network predicts in the hand frame: each un-normalised row goes to the world frame with
  /// the observation's hand_mat before aggregation (configs.md §2).
  bool eecf = false;

  /// A_out: the width of what act() returns (A_net − 3 when a 6-D rotation becomes axis-angle).
  [[nodiscard]] std::ptrdiff_t output_dim() const noexcept {
    return abs_action ? action_dim - 3 : action_dim;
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
    // The pairs the exporter writes: rotation_6d with absolute actions, axis_angle (the
    // identity) without; the output is axis_angle.
    if (p.json().find("rot_rep") != nullptr || c.abs_action) {
      ADAPT3R_RETURN_IF_ERROR(p.choice("rot_rep", {c.abs_action ? "rotation_6d" : "axis_angle"}));
      ADAPT3R_RETURN_IF_ERROR(p.choice("rot_rep_out", {"axis_angle"}));
    }
    // [pos 3 | 6-D | gripper >= 1]: the unimanual layout (configs.md §1.1).
    if (c.abs_action && c.action_dim < 10)
      return p.invalid("action_dim",
                       "must be at least 10 with rot_rep rotation_6d ([pos 3, rotation 6, "
                       "gripper]), got " +
                           std::to_string(c.action_dim));
    return c;
  }
};

}  // namespace adapt3r::policy
