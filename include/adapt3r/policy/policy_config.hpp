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
    auto pol = root.object("policy");
    if (!pol) return pol.error();
    const model::ConfigReader& p = pol.value();
    PolicyConfig c;
    auto chunk = p.integer("chunk_size", 1, 1 << 16);
    if (!chunk) return chunk.error();
    auto adim = p.integer("action_dim", 1, 1 << 12);
    if (!adim) return adim.error();
    c.chunk_size = static_cast<std::ptrdiff_t>(chunk.value());
    c.action_dim = static_cast<std::ptrdiff_t>(adim.value());
    auto agg = p.boolean_or("temporal_agg", true);
    if (!agg) return agg.error();
    auto horizon = p.integer_or("action_horizon", 8, 1, c.chunk_size);
    if (!horizon) return horizon.error();
    c.temporal_agg = agg.value();
    c.action_horizon = static_cast<std::ptrdiff_t>(horizon.value());
    return c;
  }
};

}  // namespace adapt3r::policy
