// SPDX-License-Identifier: MIT
// Shared by the policy tests: in-memory demo policies (model/demo_model.hpp's values served by a
// recording WeightStore, no file) and the bundled sample observation.
#pragma once

#include <doctest/doctest.h>

#include <string>

#include "adapt3r/model/demo_model.hpp"
#include "adapt3r/observation/observation.hpp"
#include "adapt3r/policy/policy.hpp"

namespace policy_test {

using namespace adapt3r;

/// demo_config(head) with `from` replaced by `to` (e.g. to switch temporal aggregation off).
inline std::string edited_config(const std::string& head, const std::string& from = "",
                                 const std::string& to = "") {
  std::string c = model::demo_config(head);
  if (!from.empty()) {
    const auto at = c.find(from);
    REQUIRE_MESSAGE(at != std::string::npos, from);
    c.replace(at, from.size(), to);
  }
  return c;
}

template <class Scalar>
policy::Policy<Scalar> demo_policy(const std::string& config) {
  auto rec = model::WeightStore::recorder(
      config, [](std::string_view name, const std::vector<std::uint64_t>& shape, Span<float> out) {
        model::demo_values(name, shape, 1, out);
      });
  REQUIRE(rec.ok());
  auto p = policy::Policy<Scalar>::load(rec.value());
  REQUIRE_MESSAGE(p.ok(), (p.ok() ? std::string() : p.error().what()));
  return std::move(p).value();
}

inline LoadedObservation sample_observation() {
  auto obs =
      load_observation(std::string(ADAPT3R_SOURCE_DIR) + "/data/sample/observation.safetensors",
                       ObservationSpec::libero());
  REQUIRE_MESSAGE(obs.ok(), (obs.ok() ? std::string() : obs.error().what()));
  return std::move(obs).value();
}

}  // namespace policy_test
