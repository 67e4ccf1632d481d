// SPDX-License-Identifier: MIT
// The heads' hash-recipe weights (tools/fixtures/heads.py) as an in-memory model file; no doctest,
// so bench/heads uses it too.
#pragma once

#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include "adapt3r/core/result.hpp"
#include "adapt3r/io/json.hpp"
#include "adapt3r/io/safetensors.hpp"
#include "adapt3r/io/safetensors_writer.hpp"
#include "adapt3r/model/weight_store.hpp"

namespace heads_test {

/// tools/fixtures/heads.py::hash_values: n lattice values in [-1, 1), splitmix64 of i + seed·φ64.
inline std::vector<double> hash_values(std::uint64_t n, std::uint64_t seed) {
  std::vector<double> v(n);
  const std::uint64_t offset = seed * 0x9E3779B97F4A7C15ull;
  for (std::uint64_t i = 0; i < n; ++i) {
    std::uint64_t z = i + offset;
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    z ^= z >> 31;
    v[i] = (static_cast<double>(z >> 48) - 32768.0) / 32768.0;
  }
  return v;
}

/// A tensor to put in a rebuilt model file.
struct Tensor {
  std::string name;
  std::vector<std::uint64_t> shape;
  std::vector<float> values;
};

/// The tensors a fixture's `recipe` metadata describes (the authors' state_dict order).
inline adapt3r::Result<std::vector<Tensor>> recipe_tensors(const adapt3r::io::Safetensors& file) {
  const std::string* recipe = file.metadata_value("recipe");
  if (!recipe)
    return adapt3r::make_error(adapt3r::ErrorCode::invalid_config,
                               "fixture has no 'recipe' metadata");
  ADAPT3R_TRY(auto json, adapt3r::io::parse_json(*recipe));
  std::vector<Tensor> out;
  for (const auto& e : json.items()) {
    Tensor t;
    t.name = e.find("name")->as_string();
    std::uint64_t n = 1;
    for (const auto& d : e.find("shape")->items()) {
      t.shape.push_back(d.as_uint());
      n *= d.as_uint();
    }
    t.values.resize(n);
    if (e.find("kind")->as_string() == "tril") {
      const std::uint64_t bs = t.shape.back();
      for (std::uint64_t i = 0; i < bs; ++i)
        for (std::uint64_t j = 0; j < bs; ++j) t.values[i * bs + j] = j <= i ? 1.0f : 0.0f;
    } else {
      const auto h = hash_values(n, e.find("seed")->as_uint());
      const double scale = std::ldexp(1.0, static_cast<int>(e.find("scale")->as_int()));
      const double shift = e.find("shift")->as_double();
      for (std::uint64_t i = 0; i < n; ++i) t.values[i] = static_cast<float>(h[i] * scale + shift);
    }
    out.push_back(std::move(t));
  }
  return out;
}

/// A model file in memory: the tensors plus format version and `adapt3r.config` = `config`.
inline adapt3r::Result<adapt3r::model::WeightStore> make_store(const std::vector<Tensor>& tensors,
                                                               const std::string& config) {
  adapt3r::io::SafetensorsWriter w;
  for (const auto& t : tensors)
    if (auto r = w.add<float>(t.name, t.shape,
                              adapt3r::Span<const float>(t.values.data(), t.values.size()));
        !r)
      return r.error();
  ADAPT3R_RETURN_IF_ERROR(w.set_metadata("adapt3r.format_version", "1"));
  ADAPT3R_RETURN_IF_ERROR(w.set_metadata("adapt3r.config", config));
  const auto bytes = w.serialize();
  ADAPT3R_TRY(auto st, adapt3r::io::Safetensors::parse_copy(
                           adapt3r::Span<const std::byte>(bytes.data(), bytes.size())));
  return adapt3r::model::WeightStore::from(std::move(st));
}

/// The model a recipe fixture (tests/data/heads/<case>.safetensors) describes.
inline adapt3r::Result<adapt3r::model::WeightStore> recipe_store(
    const adapt3r::io::Safetensors& file) {
  ADAPT3R_TRY(auto t, recipe_tensors(file));
  const std::string* config = file.metadata_value("adapt3r.config");
  if (!config)
    return adapt3r::make_error(adapt3r::ErrorCode::invalid_config, "fixture has no adapt3r.config");
  return make_store(t, *config);
}

}  // namespace heads_test
