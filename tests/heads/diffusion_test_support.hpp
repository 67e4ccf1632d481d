// SPDX-License-Identifier: MIT
// Test support for the Diffusion Policy head: fixture stores and the paper-size lattice weights.
#pragma once

#include <doctest/doctest.h>

#include <cstdint>
#include <string>
#include <vector>

#include "adapt3r/heads/diffusion_policy.hpp"
#include "adapt3r/io/json.hpp"
#include "adapt3r/io/safetensors.hpp"
#include "adapt3r/io/safetensors_writer.hpp"
#include "adapt3r/model/config_reader.hpp"
#include "adapt3r/model/weight_store.hpp"
#include "support/dp_lattice.hpp"

namespace dptest {

using namespace adapt3r;

inline std::string data_path(const std::string& rel) {
  return std::string(ADAPT3R_TEST_DATA_DIR) + "/" + rel;
}

inline model::WeightStore open_store(const std::string& rel) {
  auto ws = model::WeightStore::open(data_path(rel));
  REQUIRE_MESSAGE(ws.ok(), (ws.ok() ? "" : ws.error().what()));
  return std::move(ws).value();
}

/// A parsed JSON object kept alive for a ConfigReader over it.
struct Json {
  io::JsonValue value;
  explicit Json(const std::string& text) {
    auto j = io::parse_json(text);
    REQUIRE_MESSAGE(j.ok(), "bad JSON: " << text);
    value = std::move(j).value();
  }
  [[nodiscard]] model::ConfigReader reader(const std::string& path = "head") const {
    return model::ConfigReader(value, path);
  }
};

using adapt3r::test::lattice_tensor;

/// An in-memory model file holding the lattice weights of the paper-size UNet listed in the
/// fixture's "parameters" metadata, plus `networks.obs_proj` (lattice too), with `head` as
/// adapt3r.config's head. `storage` keeps the bytes alive.
inline model::WeightStore paper_store(std::vector<std::byte>& storage, std::string& head_json) {
  auto bytes = adapt3r::test::paper_dp_model_bytes(data_path("diffusion/dp_paper_pass.safetensors"),
                                                   head_json);
  REQUIRE_MESSAGE(bytes.ok(), (bytes.ok() ? "" : bytes.error().what()));
  storage = std::move(bytes).value();
  auto st = io::Safetensors::parse(Span<const std::byte>(storage.data(), storage.size()));
  REQUIRE(st.ok());
  auto ws = model::WeightStore::from(std::move(st).value());
  REQUIRE(ws.ok());
  return std::move(ws).value();
}

template <class Scalar>
heads::DiffusionPolicyHead<Scalar> load_head(
    model::WeightStore& ws, const model::ConfigReader& head,
    heads::WeightPrecision p = heads::WeightPrecision::full) {
  typename heads::DiffusionPolicyHead<Scalar>::LoadOptions o;
  o.weights = p;
  auto h = heads::DiffusionPolicyHead<Scalar>::load(ws, head, o);
  REQUIRE_MESSAGE(h.ok(), (h.ok() ? "" : h.error().what()));
  return std::move(h).value();
}

}  // namespace dptest
