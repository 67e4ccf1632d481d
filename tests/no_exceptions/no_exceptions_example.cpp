// SPDX-License-Identifier: MIT
// Built with -fno-exceptions -fno-rtti: a controller-style program that writes a model-like file
// and loads it back through the Result path only. Returns non-zero on any failed check.
#include <cstdio>
#include <vector>

#include "adapt3r/adapt3r.hpp"

int main(int argc, char** argv) {
  static_assert(!ADAPT3R_HAS_EXCEPTIONS, "this example must be compiled with -fno-exceptions");
  if (argc < 2) {
    std::fprintf(stderr, "usage: %s OUT.safetensors\n", argv[0]);
    return 2;
  }
  const std::vector<float> w{0.5f, -1.0f, 2.0f, 4.0f};
  adapt3r::io::SafetensorsWriter writer;
  if (!writer.add<float>("layer.weight", {2, 2}, adapt3r::Span<const float>(w.data(), w.size())).ok() ||
      !writer.set_metadata("adapt3r.format_version", "1").ok() || !writer.write_file(argv[1]).ok()) {
    std::fprintf(stderr, "writing failed\n");
    return 1;
  }
  auto file = adapt3r::io::Safetensors::open(argv[1]);
  if (!file) {
    std::fprintf(stderr, "%s\n", file.error().what().c_str());
    return 1;
  }
  auto weight = file.value().get("layer.weight");
  if (!weight || !adapt3r::io::check_shape(*weight.value(), {2, 2}).ok()) return 1;
  auto values = adapt3r::io::read_vector<double>(*weight.value());
  if (!values || values.value()[3] != 4.0) return 1;
  auto missing = file.value().get("layer.bias");
  if (missing.ok() || missing.error().code != adapt3r::ErrorCode::tensor_not_found) return 1;
  std::printf("no-exceptions example ok: %s\n", missing.error().what().c_str());
  return 0;
}
