// SPDX-License-Identifier: MIT
// WeightStore: a model file's tensors looked up by the authors' state_dict names, shape-checked.
//
// Models are built from a WeightStore at load time: each layer asks for its tensors by name and
// expected shape; a missing, misshaped or non-float tensor is an error naming it with expected
// and actual shape. After construction, check_all_used() reports tensors no layer asked for
// (a checkpoint for a different architecture, or an exporter bug), so nothing is silently ignored.
// The architecture comes from the file's metadata: `adapt3r.format_version` and `adapt3r.config`
// (one JSON string), so no Python or YAML is needed at run time.
//
// Cold path only (allocates). Not thread-safe while loading; the weights it fills are immutable.
#pragma once

#include <cstdint>
#include <set>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "adapt3r/core/result.hpp"
#include "adapt3r/io/json.hpp"
#include "adapt3r/io/safetensors.hpp"
#include "adapt3r/model/config_reader.hpp"

namespace adapt3r::model {

/// The model-file format version this library reads.
inline constexpr int kFormatVersion = 1;
/// Metadata keys of an adapt3r model file.
inline constexpr const char* kFormatVersionKey = "adapt3r.format_version";
inline constexpr const char* kConfigKey = "adapt3r.config";

class WeightStore {
 public:
  /// Opens a model file and parses its configuration metadata.
  [[nodiscard]] static Result<WeightStore> open(const std::string& path) {
    auto st = io::Safetensors::open(path);
    if (!st) return st.error();
    return from(std::move(st).value());
  }
  /// Wraps a validated safetensors file; checks the format version and parses `adapt3r.config`.
  [[nodiscard]] static Result<WeightStore> from(io::Safetensors file) {
    WeightStore ws(std::move(file));
    const std::string* version = ws.file_.metadata_value(kFormatVersionKey);
    if (!version)
      return make_error(ErrorCode::invalid_config, std::string("model file has no '") + kFormatVersionKey +
                                                       "' metadata: not written by tools/export_checkpoint.py?");
    if (*version != std::to_string(kFormatVersion))
      return make_error(ErrorCode::unsupported, std::string("model file format version '") + *version +
                                                    "', this library reads version " + std::to_string(kFormatVersion));
    const std::string* config = ws.file_.metadata_value(kConfigKey);
    if (!config) return make_error(ErrorCode::invalid_config, std::string("model file has no '") + kConfigKey + "' metadata");
    auto json = io::parse_json(*config);
    if (!json) {
      Error e = json.error();
      e.code = ErrorCode::invalid_config;
      e.message = std::string(kConfigKey) + ": " + e.message;
      return e;
    }
    if (!json.value().is_object()) return make_error(ErrorCode::invalid_config, std::string(kConfigKey) + " is not a JSON object");
    ws.config_ = std::move(json).value();
    return ws;
  }

  /// Wraps a safetensors file that is not a model file (component tests, custom assemblies):
  /// tensors only, no metadata checks, an empty configuration.
  [[nodiscard]] static WeightStore tensors_only(io::Safetensors file) {
    WeightStore ws(std::move(file));
    auto empty = io::parse_json("{}");
    ws.config_ = std::move(empty).value();
    return ws;
  }

  /// The root of `adapt3r.config`.
  [[nodiscard]] ConfigReader config() const { return ConfigReader(config_, ""); }
  [[nodiscard]] const io::Safetensors& file() const noexcept { return file_; }
  [[nodiscard]] bool contains(std::string_view name) const noexcept { return file_.find(name) != nullptr; }

  /// Returns the tensor `name` after checking its shape; marks it used.
  [[nodiscard]] Result<const io::TensorInfo*> tensor(std::string_view name, const std::vector<std::uint64_t>& shape) {
    const io::TensorInfo* t = file_.find(name);
    if (!t)
      return make_error(ErrorCode::tensor_not_found, "tensor '" + std::string(name) + "' (expected shape " +
                                                         io::shape_to_string(shape) + ") is missing");
    if (auto r = io::check_shape(*t, shape); !r) return r.error();
    used_.insert(t->name);
    return t;
  }

  /// Copies tensor `name` of exactly `shape` into `out` (converted to Scalar; float dtypes only).
  template <class Scalar>
  [[nodiscard]] VoidResult load(std::string_view name, const std::vector<std::uint64_t>& shape, Span<Scalar> out) {
    static_assert(std::is_floating_point_v<Scalar>, "WeightStore::load: Scalar must be float or double");
    auto t = tensor(name, shape);
    if (!t) return t.error();
    if (!io::is_float_dtype(t.value()->dtype))
      return make_error(ErrorCode::dtype_mismatch, "tensor '" + std::string(name) + "': dtype " +
                                                       std::string(io::dtype_name(t.value()->dtype)) +
                                                       ", expected F32, F16, BF16 or F64");
    return io::read_into<Scalar>(*t.value(), out);
  }

  /// Returns tensor `name` of exactly `shape` as a vector of Scalar (float dtypes only).
  template <class Scalar>
  [[nodiscard]] Result<std::vector<Scalar>> load_vector(std::string_view name, const std::vector<std::uint64_t>& shape) {
    std::uint64_t n = 1;
    for (auto d : shape) n *= d;
    std::vector<Scalar> v(static_cast<std::size_t>(n));
    if (auto r = load<Scalar>(name, shape, Span<Scalar>(v.data(), v.size())); !r) return r.error();
    return v;
  }

  /// Marks every tensor whose name starts with `prefix` as used (tensors a model knows to ignore,
  /// such as the unused CLIP layers 2–4); returns how many there were.
  std::size_t ignore_prefix(std::string_view prefix) {
    std::size_t n = 0;
    for (const auto& t : file_.tensors())
      if (std::string_view(t.name).substr(0, prefix.size()) == prefix) {
        used_.insert(t.name);
        ++n;
      }
    return n;
  }

  /// Returns unexpected_tensor naming the first tensor no layer asked for (and how many there are).
  [[nodiscard]] VoidResult check_all_used() const {
    std::size_t unused = 0;
    const io::TensorInfo* first = nullptr;
    for (const auto& t : file_.tensors())
      if (!used_.count(t.name)) {
        if (!first || t.name < first->name) first = &t;
        ++unused;
      }
    if (!first) return Ok{};
    return make_error(ErrorCode::unexpected_tensor,
                      "tensor '" + first->name + "' (shape " + io::shape_to_string(first->shape) +
                          ") is not used by the configured model" +
                          (unused > 1 ? " (and " + std::to_string(unused - 1) + " more)" : std::string()));
  }

 private:
  explicit WeightStore(io::Safetensors f) : file_(std::move(f)) {}
  io::Safetensors file_;
  io::JsonValue config_;
  std::set<std::string, std::less<>> used_;
};

}  // namespace adapt3r::model
