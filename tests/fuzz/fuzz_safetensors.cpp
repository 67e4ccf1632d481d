// SPDX-License-Identifier: MIT
// libFuzzer target: the safetensors reader on arbitrary bytes.
// Invariants checked beyond "no crash, no UB": a file the reader accepts has tensors that tile
// the data buffer exactly, converts without error where its dtype allows, and re-serialises
// through SafetensorsWriter into a file that parses to the same tensors and metadata.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <vector>

#include "adapt3r/io/safetensors.hpp"
#include "adapt3r/io/safetensors_writer.hpp"

namespace {
void require(bool cond) {
  if (!cond) std::abort();
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace adapt3r::io;
  const adapt3r::Span<const std::byte> bytes(reinterpret_cast<const std::byte*>(data), size);
  auto parsed = Safetensors::parse(bytes);
  if (!parsed) {
    require(!parsed.error().message.empty());
    return 0;
  }
  const Safetensors& st = parsed.value();
  std::uint64_t covered = 0;
  SafetensorsWriter writer;
  for (const TensorInfo& t : st.tensors()) {
    require(t.begin == covered && t.end >= t.begin);
    covered = t.end;
    require(st.find(t.name) == &t);
    if (is_float_dtype(t.dtype)) {
      require(read_vector<float>(t).ok());
      require(read_vector<double>(t).ok());
    } else if (is_integer_dtype(t.dtype) && t.dtype != DType::U64) {
      (void)read_vector<std::int64_t>(t);  // BOOL bytes other than 0/1 are an error, not a crash
    }
    require(writer.add_raw(t.name, t.dtype, t.shape, t.bytes).ok());
  }
  require(covered == size - 8 - st.header_size());
  for (const auto& kv : st.metadata()) require(writer.set_metadata(kv.first, kv.second).ok());
  const std::vector<std::byte> again = writer.serialize();
  auto reparsed = Safetensors::parse(adapt3r::Span<const std::byte>(again.data(), again.size()));
  require(reparsed.ok());
  require(reparsed.value().tensors().size() == st.tensors().size());
  require(reparsed.value().metadata().size() == st.metadata().size());
  for (const TensorInfo& t : st.tensors()) {
    const TensorInfo* u = reparsed.value().find(t.name);
    require(u && u->dtype == t.dtype && u->shape == t.shape && u->bytes.size() == t.bytes.size());
    for (std::size_t i = 0; i < t.bytes.size(); ++i) require(u->bytes[i] == t.bytes[i]);
  }
  return 0;
}
