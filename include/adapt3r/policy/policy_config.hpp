// SPDX-License-Identifier: MIT
// PolicyConfig: the `policy` object of adapt3r.config (docs/model_format.md §3.5).
#pragma once

#include <cstddef>

#include "adapt3r/core/result.hpp"
#include "adapt3r/model/config_reader.hpp"

namespace adapt3r::policy {

/// How ChunkPolicy.get_action runs the head (heads.md §1): the chunk shape, and either temporal
/// aggregation (the default: query every step) or a queue of action_horizon actions per query.
struct PolicyConfig {
  std::ptrdiff_t chunk_size = 1, action_dim = 7;
  bool temporal_agg = true;
  std::ptrdiff_t action_horizon = 8;  ///< in [1, chunk_size]; used only without temporal_agg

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
    return c;
  }
};

}  // namespace adapt3r::policy
