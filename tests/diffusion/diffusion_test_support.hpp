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

namespace dptest {

using namespace adapt3r;

inline std::string data_path(const std::string& rel) { return std::string(ADAPT3R_TEST_DATA_DIR) + "/" + rel; }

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

/// FNV-1a 32-bit of a name (tools/fixtures/diffusion.py::fnv1a32).
inline std::uint64_t fnv1a32(const std::string& s) {
  std::uint32_t h = 0x811C9DC5u;
  for (char c : s) h = (h ^ static_cast<unsigned char>(c)) * 0x01000193u;
  return h;
}

/// tools/fixtures/diffusion.py::lattice_tensor: exactly representable values seeded by the name.
inline std::vector<float> lattice_tensor(const std::string& name, const std::vector<std::uint64_t>& shape) {
  std::uint64_t n = 1, fan = 1;
  for (auto d : shape) n *= d;
  for (std::size_t i = 1; i < shape.size(); ++i) fan *= shape[i];
  if (shape.size() <= 1) fan = 16;
  int s = 0;
  while ((std::uint64_t(1) << (2 * s)) < fan) ++s;
  const bool gain = name.size() >= 14 && name.compare(name.size() - 14, 14, "block.1.weight") == 0;
  const std::uint64_t seed = fnv1a32(name);
  std::vector<float> v(static_cast<std::size_t>(n));
  for (std::uint64_t i = 0; i < n; ++i) {
    const std::uint64_t u = ((i * 2654435761ULL + seed * 97ULL) % (1ULL << 32)) >> 16;
    const double x = (static_cast<double>(u) - 32768.0) / 32768.0;
    v[static_cast<std::size_t>(i)] = static_cast<float>(gain ? 1.0 + x / 8.0 : std::ldexp(x, -s));
  }
  return v;
}

/// An in-memory model file holding the lattice weights of the paper-size UNet listed in the
/// fixture's "parameters" metadata, plus `networks.obs_proj` (lattice too), with `head` as
/// adapt3r.config's head. `storage` keeps the bytes alive.
inline model::WeightStore paper_store(std::vector<std::byte>& storage, std::string& head_json) {
  auto f = io::Safetensors::open(data_path("diffusion/dp_paper_pass.safetensors"));
  REQUIRE(f.ok());
  const std::string* params = f.value().metadata_value("parameters");
  const std::string* head = f.value().metadata_value("head");
  REQUIRE(params != nullptr);
  REQUIRE(head != nullptr);
  head_json = *head;
  auto j = io::parse_json(*params);
  REQUIRE(j.ok());
  io::SafetensorsWriter w;
  auto add = [&w](const std::string& name, const std::vector<std::uint64_t>& shape) {
    const auto v = lattice_tensor(name, shape);
    REQUIRE(w.add<float>(name, shape, Span<const float>(v.data(), v.size())).ok());
  };
  const io::JsonValue& list = j.value();
  for (std::size_t k = 0; k < list.size(); ++k) {
    std::vector<std::uint64_t> shape;
    for (const auto& d : list.values()[k].items()) shape.push_back(static_cast<std::uint64_t>(d.as_int()));
    add(list.keys()[k], shape);
  }
  add("networks.obs_proj.weight", {256, 384});
  add("networks.obs_proj.bias", {256});
  REQUIRE(w.set_metadata("adapt3r.format_version", "1").ok());
  REQUIRE(w.set_metadata("adapt3r.config", "{\"head\":" + head_json + "}").ok());
  storage = w.serialize();
  auto st = io::Safetensors::parse(Span<const std::byte>(storage.data(), storage.size()));
  REQUIRE(st.ok());
  auto ws = model::WeightStore::from(std::move(st).value());
  REQUIRE(ws.ok());
  return std::move(ws).value();
}

template <class Scalar>
heads::DiffusionPolicyHead<Scalar> load_head(model::WeightStore& ws, const model::ConfigReader& head,
                                            heads::WeightPrecision p = heads::WeightPrecision::full) {
  typename heads::DiffusionPolicyHead<Scalar>::LoadOptions o;
  o.weights = p;
  auto h = heads::DiffusionPolicyHead<Scalar>::load(ws, head, o);
  REQUIRE_MESSAGE(h.ok(), (h.ok() ? "" : h.error().what()));
  return std::move(h).value();
}

}  // namespace dptest
