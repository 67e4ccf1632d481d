// SPDX-License-Identifier: MIT
// Shared by the encoder tests: fixture paths, the end-to-end fixtures, the lattice weights of the
// reference-size case, and a rewriter that derives broken model files from a good one.
#pragma once

#include <doctest/doctest.h>

#include <cmath>
#include <cstdint>
#include <functional>
#include <iterator>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "adapt3r/encoder/adapt3r_encoder.hpp"
#include "adapt3r/encoder/attention_extractor.hpp"
#include "adapt3r/io/safetensors.hpp"
#include "adapt3r/io/safetensors_writer.hpp"
#include "adapt3r/model/weight_store.hpp"
#include "adapt3r/observation/observation.hpp"
#include "adapt3r/policy/action_normalizer.hpp"
#include "adapt3r/policy/policy_config.hpp"
#include "support/reduced.hpp"

namespace encoder_test {

using namespace adapt3r;
using Shape = std::vector<std::uint64_t>;

inline std::string data_path(const std::string& name) {
  return std::string(ADAPT3R_TEST_DATA_DIR) + "/encoder/" + name;
}

inline model::WeightStore open_store(const std::string& name) {
  auto ws = model::WeightStore::open(data_path(name));
  REQUIRE_MESSAGE(ws.ok(), (ws.ok() ? std::string() : ws.error().what()));
  return std::move(ws).value();
}

/// A fixture that is not a model file (expected outputs and inputs): tensors by name.
class Expected {
 public:
  explicit Expected(const std::string& name) {
    auto st = io::Safetensors::open(data_path(name));
    REQUIRE_MESSAGE(st.ok(), (st.ok() ? std::string() : st.error().what()));
    file_ = std::make_unique<io::Safetensors>(std::move(st).value());
  }
  template <class T>
  std::vector<T> get(const std::string& name) const {
    auto t = file_->get(name);
    REQUIRE_MESSAGE(t.ok(), name);
    auto v = io::read_vector<T>(*t.value());
    REQUIRE_MESSAGE(v.ok(), name);
    return std::move(v).value();
  }
  [[nodiscard]] std::uint64_t dim(const std::string& name, std::size_t i) const {
    auto t = file_->get(name);
    REQUIRE_MESSAGE(t.ok(), name);
    REQUIRE(i < t.value()->shape.size());
    return t.value()->shape[i];
  }
  [[nodiscard]] bool has(const std::string& name) const { return file_->find(name) != nullptr; }
  [[nodiscard]] const io::Safetensors& file() const { return *file_; }

 private:
  std::unique_ptr<io::Safetensors> file_;
};

/// tools/fixtures/pooling.py::lattice: exactly representable values from a counter hash.
inline std::vector<float> lattice(std::size_t n, std::uint64_t seed, int log2_scale) {
  std::vector<float> v(n);
  for (std::size_t i = 0; i < n; ++i) {
    const std::uint64_t u =
        ((static_cast<std::uint64_t>(i) * 2654435761ULL + seed * 97ULL) % (1ULL << 32)) >> 16;
    v[i] = static_cast<float>(std::ldexp((static_cast<double>(u) - 32768.0) / 32768.0, log2_scale));
  }
  return v;
}

/// The reference-size extractor (512 x 180 -> hidden 256, 4 heads -> 256) with the lattice
/// weights of tools/fixtures/pooling.py::_reference_size, as an in-memory model file.
inline model::WeightStore reference_size_store(std::vector<std::byte>& storage) {
  const std::uint64_t in = 180, h = 256, nq = 4, out = 256;
  const std::vector<std::pair<std::string, Shape>> order = {
      {"queries", {nq, h}},
      {"K_mlp.0.weight", {h, in}},
      {"K_mlp.0.bias", {h}},
      {"K_mlp.3.weight", {h, h}},
      {"K_mlp.3.bias", {h}},
      {"K_mlp.6.weight", {h, h}},
      {"K_mlp.6.bias", {h}},
      {"K_mlp.9.weight", {h, h}},
      {"K_mlp.9.bias", {h}},
      {"V_mlp.0.weight", {h, in}},
      {"V_mlp.0.bias", {h}},
      {"V_mlp.3.weight", {h, h}},
      {"V_mlp.3.bias", {h}},
      {"V_mlp.6.weight", {h, h}},
      {"V_mlp.6.bias", {h}},
      {"V_mlp.9.weight", {h, h}},
      {"V_mlp.9.bias", {h}},
      {"final_projection.weight", {out, nq * h}},
      {"final_projection.bias", {out}}};
  io::SafetensorsWriter w;
  for (std::size_t k = 0; k < order.size(); ++k) {
    const auto& [name, shape] = order[k];
    std::uint64_t n = 1;
    for (auto d : shape) n *= d;
    const std::uint64_t fan = shape.size() == 2 ? shape[1] : 16;
    const int scale = name == "queries" ? 0 : (fan <= 256 ? -4 : -5);
    const auto v = lattice(static_cast<std::size_t>(n), 11 + k, scale);
    REQUIRE(w.add<float>("encoder.pointcloud_extractor." + name, shape,
                         Span<const float>(v.data(), v.size()))
                .ok());
  }
  REQUIRE(w.set_metadata("adapt3r.format_version", "1").ok());
  REQUIRE(
      w.set_metadata(
           "adapt3r.config",
           R"({"encoder":{"hidden_dim":60,"do_image":true,"do_lang":true,"do_pos":true,"do_rgb":false,)"
           R"("xyz_proj_type":"nerf","extractor":{"hidden_dim":256,"num_heads":4,)"
           R"("use_layernorm":false,"final_norm":"none","out_channels":256}}})")
          .ok());
  storage = w.serialize();
  auto st = io::Safetensors::parse(Span<const std::byte>(storage.data(), storage.size()));
  REQUIRE(st.ok());
  auto ws = model::WeightStore::from(std::move(st).value());
  REQUIRE(ws.ok());
  return std::move(ws).value();
}

/// The reference-size input: lattice x [512, 180] and mask m % 5 != 0 && m % 7 != 3.
inline std::vector<float> reference_size_input() { return lattice(512 * 180, 3, 0); }
inline std::unique_ptr<bool[]> reference_size_mask() {
  auto m = std::make_unique<bool[]>(512);
  for (std::size_t i = 0; i < 512; ++i) m[i] = (i % 5 != 0) && (i % 7 != 3);
  return m;
}

/// Edits applied to a copy of a model file: tensors to drop, replace or add, and a config text
/// substitution.
struct Edit {
  std::vector<std::string> drop;
  std::map<std::string, std::pair<Shape, std::vector<float>>>
      replace_f32;  // name -> (shape, values)
  std::map<std::string, std::pair<Shape, std::vector<std::int64_t>>> replace_i64;
  std::string config_from, config_to;  // substring replaced once in adapt3r.config
};

/// Returns a WeightStore over `name` with `edit` applied (the buffer lives in `storage`).
inline Result<model::WeightStore> edited_store(const std::string& name, const Edit& edit,
                                               std::vector<std::byte>& storage) {
  auto st = io::Safetensors::open(data_path(name));
  REQUIRE(st.ok());
  io::SafetensorsWriter w;
  for (const auto& t : st.value().tensors()) {
    bool skip = false;
    for (const auto& d : edit.drop) skip = skip || d == t.name;
    if (skip || edit.replace_f32.count(t.name) || edit.replace_i64.count(t.name)) continue;
    REQUIRE(w.add_raw(t.name, t.dtype, t.shape, t.bytes).ok());
  }
  for (const auto& [n, sv] : edit.replace_f32)
    REQUIRE(w.add<float>(n, sv.first, Span<const float>(sv.second.data(), sv.second.size())).ok());
  for (const auto& [n, sv] : edit.replace_i64)
    REQUIRE(w.add<std::int64_t>(n, sv.first,
                                Span<const std::int64_t>(sv.second.data(), sv.second.size()))
                .ok());
  for (const auto& [k, v] : st.value().metadata()) {
    std::string value = v;
    if (k == "adapt3r.config" && !edit.config_from.empty()) {
      const auto pos = value.find(edit.config_from);
      REQUIRE_MESSAGE(pos != std::string::npos, "config text not found: " << edit.config_from);
      value.replace(pos, edit.config_from.size(), edit.config_to);
    }
    REQUIRE(w.set_metadata(k, value).ok());
  }
  storage = w.serialize();
  ADAPT3R_TRY(auto parsed,
              io::Safetensors::parse(Span<const std::byte>(storage.data(), storage.size())));
  return model::WeightStore::from(std::move(parsed));
}

/// Reads a BOOL tensor.
inline std::unique_ptr<bool[]> load_mask(const io::Safetensors& file, const std::string& name) {
  const io::TensorInfo* t = file.find(name);
  REQUIRE(t != nullptr);
  REQUIRE(t->dtype == io::DType::BOOL);
  auto m = std::make_unique<bool[]>(t->bytes.size());
  for (std::size_t i = 0; i < t->bytes.size(); ++i)
    m[i] = static_cast<unsigned char>(t->bytes[i]) != 0;
  return m;
}

/// max |a - b|.
template <class A, class B>
double abs_err(const A& a, const B& b) {
  REQUIRE(a.size() == b.size());
  double err = 0;
  for (std::size_t i = 0; i < a.size(); ++i)
    err = std::max(err, std::abs(static_cast<double>(a[i]) - static_cast<double>(b[i])));
  return err;
}

/// max |a - b| / max(max |b|, 1e-30): the error relative to the output scale.
template <class A, class B>
double rel_err(const A& a, const B& b) {
  REQUIRE(a.size() == b.size());
  double err = 0, scale = 1e-30;
  for (std::size_t i = 0; i < a.size(); ++i) {
    err = std::max(err, std::abs(static_cast<double>(a[i]) - static_cast<double>(b[i])));
    scale = std::max(scale, std::abs(static_cast<double>(b[i])));
  }
  return err / scale;
}

/// Every element equal (as doubles; -0 == 0).
template <class A, class B>
bool bitwise_equal(const A& a, const std::vector<B>& b) {
  if (a.size() != b.size()) return false;
  for (std::size_t i = 0; i < b.size(); ++i)
    if (static_cast<double>(a[i]) != static_cast<double>(b[i])) return false;
  return true;
}

/// The end-to-end fixture configurations (tools/fixtures/encoder_e2e.py).
inline constexpr const char* kConfigs[] = {
    "reference", "h120_pos_ln", "mimicgen_none", "native_fp32", "rgb", "three_cam", "resnet50"};
/// The configurations the suites run: all seven, or reduced (support/reduced.hpp) the five small
/// ones, which still cover the fp16 and native deprojection, per-point RGB, three cameras at a
/// non-square size, the torchvision backbone and every exact stage.
inline std::vector<const char*> configs() {
  if (adapt3r::test::kReduced)
    return {"h120_pos_ln", "mimicgen_none", "rgb", "three_cam", "resnet50"};
  return std::vector<const char*>(std::begin(kConfigs), std::end(kConfigs));
}
/// The configuration the double-precision and thread-count checks run on.
inline const char* main_config() { return adapt3r::test::kReduced ? "h120_pos_ln" : "reference"; }

/// An end-to-end fixture (tests/data/encoder/e2e_<cfg>.*): model, observation, expected stages.
struct Fixture {
  std::string cfg;
  model::WeightStore ws;
  LoadedObservation obs;
  Expected expected;
};

inline Fixture open_fixture(const std::string& cfg) {
  auto ws = model::WeightStore::open(data_path("e2e_" + cfg + ".model.safetensors"));
  REQUIRE_MESSAGE(ws.ok(), (ws.ok() ? std::string() : ws.error().what()));
  auto obs = load_observation(data_path("e2e_" + cfg + ".obs.safetensors"));
  REQUIRE_MESSAGE(obs.ok(), (obs.ok() ? std::string() : obs.error().what()));
  return Fixture{cfg, std::move(ws).value(), std::move(obs).value(),
                 Expected("e2e_" + cfg + ".expected.safetensors")};
}

/// The fixture's encoder; checks that the encoder and the action normalizer use every tensor.
template <class Scalar>
encoder::Adapt3REncoder<Scalar> load_encoder(Fixture& f) {
  auto e = encoder::Adapt3REncoder<Scalar>::load(f.ws);
  REQUIRE_MESSAGE(e.ok(), (e.ok() ? std::string() : e.error().what()));
  // The export keeps the action limits too: the policy's side of the normalizer reads them.
  auto pc = policy::PolicyConfig::read(f.ws.config());
  REQUIRE(pc.ok());
  auto an = policy::ActionNormalizer<Scalar>::load(f.ws, f.ws.config(), pc.value().chunk_size,
                                                   pc.value().action_dim);
  REQUIRE_MESSAGE(an.ok(), (an.ok() ? std::string() : an.error().what()));
  const auto used = f.ws.check_all_used();
  CHECK_MESSAGE(used.ok(), (used.ok() ? std::string() : used.error().what()));
  return std::move(e).value();
}

}  // namespace encoder_test
