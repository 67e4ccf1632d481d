// SPDX-License-Identifier: MIT
// Test helper: assembles raw safetensors bytes from a header string and a data buffer.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace adapt3r::test {

/// Returns [u64 LE length][header][data]; `declared_length` overrides the length field.
inline std::vector<std::byte> safetensors_bytes(const std::string& header, std::size_t data_size,
                                                std::uint64_t declared_length = UINT64_MAX) {
  const std::uint64_t n = declared_length == UINT64_MAX ? header.size() : declared_length;
  std::vector<std::byte> out(8 + header.size() + data_size, std::byte{0});
  for (int i = 0; i < 8; ++i)
    out[static_cast<std::size_t>(i)] = static_cast<std::byte>((n >> (8 * i)) & 0xffu);
  for (std::size_t i = 0; i < header.size(); ++i) out[8 + i] = static_cast<std::byte>(header[i]);
  for (std::size_t i = 0; i < data_size; ++i)
    out[8 + header.size() + i] = static_cast<std::byte>(i * 37u + 11u);
  return out;
}

}  // namespace adapt3r::test
