// SPDX-License-Identifier: MIT
// Prints the tensors and metadata of a safetensors file: name, dtype, shape, and a few values.
//
//   01_inspect_safetensors FILE.safetensors
#include <cstdio>
#include <exception>
#include <string>
#include <vector>

#include "adapt3r/io/safetensors.hpp"

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: %s FILE.safetensors\n", argv[0]);
    return 2;
  }
  auto file = adapt3r::io::Safetensors::open(argv[1]);
  if (!file) {
    std::fprintf(stderr, "error: %s\n", file.error().what().c_str());
    return 1;
  }
  const auto& st = file.value();
  std::printf("%s: %zu tensors, header %llu bytes, %s\n", argv[1], st.tensors().size(),
              static_cast<unsigned long long>(st.header_size()),
              st.memory_mapped() ? "memory-mapped" : "read");
  for (const auto& [key, value] : st.metadata())
    std::printf("  metadata %s = %.100s%s\n", key.c_str(), value.c_str(),
                value.size() > 100 ? "..." : "");
  for (const auto& t : st.tensors()) {
    std::printf("  %-40s %-5s %-18s", t.name.c_str(),
                std::string(adapt3r::io::dtype_name(t.dtype)).c_str(),
                adapt3r::io::shape_to_string(t.shape).c_str());
    if (adapt3r::io::is_float_dtype(t.dtype) || adapt3r::io::is_integer_dtype(t.dtype)) {
      auto v = adapt3r::io::read_vector<double>(t);
      std::vector<double> values;
      if (v) {
        values = std::move(v).value();
      } else if (auto i = adapt3r::io::read_vector<long long>(t)) {
        for (long long x : i.value()) values.push_back(static_cast<double>(x));
      }
      for (std::size_t k = 0; k < values.size() && k < 4; ++k) std::printf(" %.6g", values[k]);
      if (values.size() > 4) std::printf(" ...");
    }
    std::printf("\n");
  }
  return 0;
}
