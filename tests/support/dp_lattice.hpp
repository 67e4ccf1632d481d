// SPDX-License-Identifier: MIT
// The paper-size Diffusion Policy UNet with counter-hash lattice weights, shared by the DP tests
// and bench/diffusion: tools/fixtures/diffusion.py::lattice_tensor reimplemented, and a model
// file built from the parameter list in tests/data/diffusion/dp_paper_pass.safetensors.
#pragma once

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "adapt3r/core/result.hpp"
#include "adapt3r/core/span.hpp"
#include "adapt3r/io/json.hpp"
#include "adapt3r/io/safetensors.hpp"
#include "adapt3r/io/safetensors_writer.hpp"

namespace adapt3r::test {

/// FNV-1a 32-bit of a name (tools/fixtures/diffusion.py::fnv1a32).
inline std::uint64_t fnv1a32(const std::string& s) {
  std::uint32_t h = 0x811C9DC5u;
  for (char c : s) h = (h ^ static_cast<unsigned char>(c)) * 0x01000193u;
  return h;
}

/// tools/fixtures/diffusion.py::lattice_tensor: exactly representable values seeded by the name.
inline std::vector<float> lattice_tensor(const std::string& name,
                                         const std::vector<std::uint64_t>& shape) {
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

/// Serialises a model file with lattice weights for every tensor the fixture at `fixture_path`
/// lists in its "parameters" metadata, plus `networks.obs_proj` [256, 384], and the fixture's
/// "head" as adapt3r.config's head (also returned in head_json).
inline Result<std::vector<std::byte>> paper_dp_model_bytes(const std::string& fixture_path,
                                                           std::string& head_json) {
  ADAPT3R_TRY(auto f, io::Safetensors::open(fixture_path));
  const std::string* params = f.metadata_value("parameters");
  const std::string* head = f.metadata_value("head");
  if (params == nullptr || head == nullptr)
    return make_error(ErrorCode::invalid_argument,
                      fixture_path + ": no 'parameters' or 'head' metadata");
  head_json = *head;
  ADAPT3R_TRY(auto j, io::parse_json(*params));
  io::SafetensorsWriter w;
  auto add = [&w](const std::string& name, const std::vector<std::uint64_t>& shape) {
    const auto v = lattice_tensor(name, shape);
    return w.add<float>(name, shape, Span<const float>(v.data(), v.size()));
  };
  const io::JsonValue& list = j;
  for (std::size_t k = 0; k < list.size(); ++k) {
    std::vector<std::uint64_t> shape;
    for (const auto& d : list.values()[k].items())
      shape.push_back(static_cast<std::uint64_t>(d.as_int()));
    ADAPT3R_RETURN_IF_ERROR(add(list.keys()[k], shape));
  }
  ADAPT3R_RETURN_IF_ERROR(add("networks.obs_proj.weight", {256, 384}));
  ADAPT3R_RETURN_IF_ERROR(add("networks.obs_proj.bias", {256}));
  ADAPT3R_RETURN_IF_ERROR(w.set_metadata("adapt3r.format_version", "1"));
  ADAPT3R_RETURN_IF_ERROR(w.set_metadata("adapt3r.config", "{\"head\":" + head_json + "}"));
  return w.serialize();
}

}  // namespace adapt3r::test
