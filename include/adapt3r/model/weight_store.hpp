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
#include <deque>
#include <functional>
#include <set>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "adapt3r/core/index.hpp"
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
    ADAPT3R_TRY(auto st, io::Safetensors::open(path));
    return from(std::move(st));
  }
  /// Wraps a validated safetensors file; checks the format version and parses `adapt3r.config`.
  [[nodiscard]] static Result<WeightStore> from(io::Safetensors file) {
    WeightStore ws(std::move(file));
    const std::string* version = ws.file_.metadata_value(kFormatVersionKey);
    if (!version)
      return make_error(ErrorCode::invalid_config,
                        std::string("model file has no '") + kFormatVersionKey +
                            "' metadata: not written by tools/export_checkpoint.py?");
    if (*version != std::to_string(kFormatVersion))
      return make_error(ErrorCode::unsupported, std::string("model file format version '") +
                                                    *version + "', this library reads version " +
                                                    std::to_string(kFormatVersion));
    const std::string* config = ws.file_.metadata_value(kConfigKey);
    if (!config)
      return make_error(ErrorCode::invalid_config,
                        std::string("model file has no '") + kConfigKey + "' metadata");
    auto json = io::parse_json(*config);
    if (!json) {
      Error e = json.error();
      e.code = ErrorCode::invalid_config;
      e.message = std::string(kConfigKey) + ": " + e.message;
      return e;
    }
    if (!json.value().is_object())
      return make_error(ErrorCode::invalid_config,
                        std::string(kConfigKey) + " is not a JSON object");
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

  /// Fills a recorded tensor: (name, shape, values out).
  using RecordFill =
      std::function<void(std::string_view, const std::vector<std::uint64_t>&, Span<float>)>;

  /// A store with no file that records what a model asks for: every load() succeeds, with the
  /// values `fill` gives (zeros without one), and adds (name, shape) to recorded(). Used to list a
  /// configuration's tensors and to build demo weights (model/demo_model.hpp). `config_json`
  /// becomes config().
  [[nodiscard]] static Result<WeightStore> recorder(const std::string& config_json,
                                                    RecordFill fill = {}) {
    static constexpr unsigned char kEmpty[] = {2, 0, 0, 0, 0, 0, 0, 0, '{', '}'};
    ADAPT3R_TRY(auto empty, io::Safetensors::parse_copy(Span<const std::byte>(
                                reinterpret_cast<const std::byte*>(kEmpty), sizeof kEmpty)));
    WeightStore ws(std::move(empty));
    ADAPT3R_TRY(auto json, io::parse_json(config_json));
    if (!json.is_object())
      return make_error(ErrorCode::invalid_config,
                        std::string(kConfigKey) + " is not a JSON object");
    ws.config_ = std::move(json);
    ws.recording_ = true;
    ws.fill_ = std::move(fill);
    return ws;
  }

  /// The values a recorder() served for a recorded tensor (empty for an unknown name).
  [[nodiscard]] Span<const float> recorded_values(std::string_view name) const noexcept {
    for (std::size_t i = 0; i < recorded_.size(); ++i)
      if (recorded_[i].first == name) return {fake_[i].values.data(), fake_[i].values.size()};
    return {};
  }

  /// Tensors requested from a recorder(), in request order (each name once).
  [[nodiscard]] const std::vector<std::pair<std::string, std::vector<std::uint64_t>>>& recorded()
      const noexcept {
    return recorded_;
  }

  /// The root of `adapt3r.config`.
  [[nodiscard]] ConfigReader config() const { return ConfigReader(config_, ""); }
  [[nodiscard]] const io::Safetensors& file() const noexcept { return file_; }
  /// True if the file has tensor `name` (a recorder serves every name: always true).
  [[nodiscard]] bool contains(std::string_view name) const noexcept {
    return recording_ || file_.find(name) != nullptr;
  }

  /// Returns the tensor `name` after checking its shape; marks it used.
  [[nodiscard]] Result<const io::TensorInfo*> tensor(std::string_view name,
                                                     const std::vector<std::uint64_t>& shape) {
    if (recording_) return record(name, shape);
    const io::TensorInfo* t = file_.find(name);
    if (!t)
      return make_error(ErrorCode::tensor_not_found,
                        "tensor '" + std::string(name) + "' (expected shape " +
                            io::shape_to_string(shape) + ") is missing");
    ADAPT3R_RETURN_IF_ERROR(io::check_shape(*t, shape));
    used_.insert(t->name);
    return t;
  }

  /// Copies tensor `name` of exactly `shape` into `out` (converted to Scalar; float dtypes only).
  template <class Scalar>
  [[nodiscard]] VoidResult load(std::string_view name, const std::vector<std::uint64_t>& shape,
                                Span<Scalar> out) {
    static_assert(std::is_floating_point_v<Scalar>,
                  "WeightStore::load: Scalar must be float or double");
    if (recording_) {
      std::uint64_t n = 1;
      for (auto d : shape) n *= d;
      if (n != out.size())
        return make_error(ErrorCode::invalid_argument,
                          "tensor '" + std::string(name) + "': output size mismatch");
      ADAPT3R_RETURN_IF_ERROR(record(name, shape));
      const Span<const float> values = recorded_values(name);
      if (values.size() != out.size())
        return make_error(ErrorCode::shape_mismatch,
                          "tensor '" + std::string(name) + "' requested with two shapes");
      for (std::size_t i = 0; i < out.size(); ++i) out[i] = static_cast<Scalar>(values[i]);
      return Ok{};
    }
    ADAPT3R_TRY(auto t, tensor(name, shape));
    if (!io::is_float_dtype(t->dtype))
      return make_error(ErrorCode::dtype_mismatch, "tensor '" + std::string(name) + "': dtype " +
                                                       std::string(io::dtype_name(t->dtype)) +
                                                       ", expected F32, F16, BF16 or F64");
    return io::read_into<Scalar>(*t, out);
  }

  /// Returns tensor `name` of exactly `shape` as a vector of Scalar (float dtypes only).
  template <class Scalar>
  [[nodiscard]] Result<std::vector<Scalar>> load_vector(std::string_view name,
                                                        const std::vector<std::uint64_t>& shape) {
    // Check before allocating: `shape` comes from the configuration, which may claim sizes the
    // file does not hold (tests/fuzz/regressions/model_file/).
    std::uint64_t numel = 1;
    for (auto d : shape) numel *= d;
    if (!recording_) {
      ADAPT3R_TRY(auto t, tensor(name, shape));
      numel = t->numel;
    }
    std::vector<Scalar> v(to_size(numel));
    ADAPT3R_RETURN_IF_ERROR(load<Scalar>(name, shape, Span<Scalar>(v.data(), v.size())));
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

  /// Marks as used every tensor named `prefix` + i + "." + ... with a decimal index i in
  /// [first, last) (numbered layers a model knows to skip); one pass over the names whatever the
  /// range, so a huge configured layer count costs nothing. Returns how many there were.
  std::size_t ignore_indexed(std::string_view prefix, std::int64_t first, std::int64_t last) {
    constexpr std::int64_t kMaxIndexPrefix = (INT64_MAX - 9) / 10;
    std::size_t n = 0;
    for (const auto& t : file_.tensors()) {
      const std::string_view name(t.name);
      if (name.substr(0, prefix.size()) != prefix) continue;
      std::size_t i = prefix.size();
      std::int64_t index = 0;
      // Stops once the number reaches `last` (it cannot match then) or could overflow.
      for (; i < name.size() && name[i] >= '0' && name[i] <= '9' && index < last &&
             index < kMaxIndexPrefix;
           ++i)
        index = index * 10 + (name[i] - '0');
      if (i > prefix.size() && i < name.size() && name[i] == '.' && index >= first &&
          index < last) {
        used_.insert(t.name);
        ++n;
      }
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
    return make_error(
        ErrorCode::unexpected_tensor,
        "tensor '" + first->name + "' (shape " + io::shape_to_string(first->shape) +
            ") is not used by the configured model" +
            (unused > 1 ? " (and " + std::to_string(unused - 1) + " more)" : std::string()));
  }

 private:
  explicit WeightStore(io::Safetensors f) : file_(std::move(f)) {}

  // Recorder: notes (name, shape) once and serves an F32 tensor of zeros.
  Result<const io::TensorInfo*> record(std::string_view name,
                                       const std::vector<std::uint64_t>& shape) {
    for (std::size_t i = 0; i < recorded_.size(); ++i)
      if (recorded_[i].first == name) return &fake_[i].info;
    std::uint64_t n = 1;
    for (auto d : shape) n *= d;
    recorded_.emplace_back(std::string(name), shape);
    Fake& f = fake_.emplace_back();
    f.values.assign(to_size(n), 0.0f);
    if (fill_) fill_(name, shape, Span<float>(f.values.data(), f.values.size()));
    f.info.name = std::string(name);
    f.info.dtype = io::DType::F32;
    f.info.shape = shape;
    f.info.numel = n;
    f.info.end = n * 4;
    // Host byte order: a recorder's data is read through load(), never through the reader.
    f.info.bytes = Span<const std::byte>(reinterpret_cast<const std::byte*>(f.values.data()),
                                         f.values.size() * 4);
    return &f.info;
  }
  struct Fake {
    io::TensorInfo info;
    std::vector<float> values;
  };
  io::Safetensors file_;
  io::JsonValue config_;
  std::set<std::string, std::less<>> used_;
  bool recording_ = false;
  std::vector<std::pair<std::string, std::vector<std::uint64_t>>> recorded_;
  std::deque<Fake> fake_;  // stable addresses for the TensorInfo pointers handed out
  RecordFill fill_;
};

}  // namespace adapt3r::model
