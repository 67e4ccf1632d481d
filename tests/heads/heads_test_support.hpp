// SPDX-License-Identifier: MIT
// Test support for the heads: model stores built from the fixtures (stored weights or the hash recipe).
#pragma once

#include <doctest/doctest.h>

#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include "adapt3r/io/json.hpp"
#include "adapt3r/io/safetensors.hpp"
#include "adapt3r/io/safetensors_writer.hpp"
#include "adapt3r/model/weight_store.hpp"
#include "heads_recipe.hpp"
#include "nn/fixture.hpp"

namespace heads_test {

/// The tensors the recipe of fixture `rel` (tests/data/...) describes.
inline std::vector<Tensor> recipe_tensors(const std::string& rel) {
  auto st = adapt3r::io::Safetensors::open(std::string(ADAPT3R_TEST_DATA_DIR) + "/" + rel);
  REQUIRE(st.ok());
  auto t = heads_test::recipe_tensors(st.value());
  REQUIRE_MESSAGE(t.ok(), (t.ok() ? "" : t.error().what()));
  return std::move(t).value();
}

/// The model tensors stored in a fixture file (everything but the inputs and outputs).
inline std::vector<Tensor> stored_tensors(const adapt3r::io::Safetensors& st) {
  std::vector<Tensor> out;
  for (const auto& info : st.tensors()) {
    if (info.name == "z_perc" || info.name == "z_low" || info.name == "lang" ||
        info.name.rfind("actions", 0) == 0)
      continue;
    auto v = adapt3r::io::read_vector<float>(info);
    REQUIRE(v.ok());
    out.push_back({info.name, info.shape, std::move(v).value()});
  }
  return out;
}

/// A stored fixture's model tensors and configuration (heads/*_small, diffusion/dp_small).
struct SmallModel {
  std::vector<Tensor> tensors;
  std::string config;
  explicit SmallModel(const std::string& rel) {
    auto st = adapt3r::io::Safetensors::open(std::string(ADAPT3R_TEST_DATA_DIR) + "/" + rel);
    REQUIRE(st.ok());
    tensors = stored_tensors(st.value());
    config = *st.value().metadata_value("adapt3r.config");
  }
};

/// Every value is exactly zero (what a head writes on a non-ok status).
template <class Scalar>
bool all_zero(const std::vector<Scalar>& v) {
  for (Scalar x : v)
    if (x != Scalar(0)) return false;
  return true;
}

inline bool contains(const std::string& s, const std::string& part) {
  return s.find(part) != std::string::npos;
}

/// make_store, failing the test on error.
inline adapt3r::model::WeightStore store(const std::vector<Tensor>& tensors,
                                         const std::string& config) {
  auto ws = make_store(tensors, config);
  REQUIRE_MESSAGE(ws.ok(), (ws.ok() ? "" : ws.error().what()));
  return std::move(ws).value();
}

/// The fixture's head object as a ConfigReader over `store`'s configuration.
inline adapt3r::model::ConfigReader head_config(const adapt3r::model::WeightStore& ws) {
  auto head = ws.config().object("head");
  REQUIRE(head.ok());
  return head.value();
}

}  // namespace heads_test
