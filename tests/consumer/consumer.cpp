// SPDX-License-Identifier: MIT
// A downstream program: uses the umbrella header through the adapt3r::adapt3r target.
#include <cstdio>
#include <vector>

#include <adapt3r/adapt3r.hpp>

int main() {
  const std::vector<float> v{1.0f, 2.0f};
  adapt3r::io::SafetensorsWriter w;
  if (!w.add<float>("v", {2}, adapt3r::Span<const float>(v.data(), v.size())).ok()) return 1;
  const auto bytes = w.serialize();
  auto st =
      adapt3r::io::Safetensors::parse(adapt3r::Span<const std::byte>(bytes.data(), bytes.size()));
  if (!st || st.value().tensors().size() != 1) return 1;
  std::printf("consumer ok (adapt3r %s)\n", adapt3r::version_string());
  return 0;
}
