// SPDX-License-Identifier: MIT
// libFuzzer target: arbitrary bytes as the `adapt3r.config` JSON of a model file, through
// WeightStore::from and every configuration reader of the encoder.
// Invariants beyond "no crash, no UB": a rejected config is an invalid_config (or unsupported)
// error with a message; an accepted one holds the values the readers promise (positive sizes in
// their documented ranges, num_heads | hidden_dim, in_channels = point_feature_channels, ...).
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "adapt3r/encoder/adapt3r_encoder.hpp"
#include "adapt3r/encoder/attention_extractor.hpp"
#include "adapt3r/encoder/mlp_proj.hpp"
#include "adapt3r/encoder/task_encoder.hpp"
#include "adapt3r/io/json.hpp"
#include "adapt3r/io/safetensors.hpp"
#include "adapt3r/io/safetensors_writer.hpp"
#include "adapt3r/model/config_reader.hpp"
#include "adapt3r/model/weight_store.hpp"
#include "fuzz_support.hpp"

using namespace adapt3r;
using adapt3r_fuzz::require;

namespace {

void require_config_error(const Error& e) {
  require(e.code == ErrorCode::invalid_config || e.code == ErrorCode::unsupported, "config error code");
  require(!e.message.empty(), "config error message");
}

void check_encoder(const model::ConfigReader& enc) {
  auto channels = encoder::point_feature_channels(enc);
  if (channels) {
    require(channels.value() >= 0, "point_feature_channels >= 0");
  } else {
    require_config_error(channels.error());
  }

  auto ex = encoder::AttentionExtractorConfig::read(enc);
  if (ex) {
    const auto& c = ex.value();
    require(channels.ok() && c.in_channels == channels.value(), "extractor in_channels = point_feature_channels");
    require(c.hidden_dim >= 1 && c.hidden_dim <= (1 << 16), "extractor hidden_dim range");
    require(c.num_heads >= 1 && c.num_heads <= (1 << 12), "extractor num_heads range");
    require(c.hidden_dim % c.num_heads == 0, "num_heads divides hidden_dim");
    require(c.out_channels >= 1 && c.out_channels <= (1 << 16), "extractor out_channels range");
  } else {
    require_config_error(ex.error());
  }

  auto mlp = encoder::MLPProjConfig::read(enc);
  if (mlp) {
    const auto& c = mlp.value();
    require(c.num_layers >= 1 && c.num_layers <= 64, "MLPProj num_layers range");
    require(c.output_size >= 1 && c.output_size <= (1 << 16), "MLPProj output_size range");
    require(c.input_size >= 0, "MLPProj input_size >= 0");
    require(c.num_layers == 1 || (c.hidden_size >= 1 && c.hidden_size <= (1 << 16)), "MLPProj hidden_size");
  } else {
    require_config_error(mlp.error());
  }

  auto task = encoder::TaskEncoderConfig::read(enc);
  if (task) {
    const auto& c = task.value();
    require(c.embed_dim >= 1 && c.embed_dim <= (1 << 16), "TaskEncoder embed_dim range");
    if (c.type == encoder::TaskInput::vector)
      require(c.input_dim >= 1 && c.input_dim <= (1 << 16), "TaskEncoder input_dim range");
    else
      require(c.n_tasks >= 1 && c.n_tasks <= (1 << 24), "TaskEncoder n_tasks range");
  } else {
    require_config_error(task.error());
  }

  // The generic getters on the fields the model format names (docs/model_format.md §3.2).
  for (const char* key : {"hidden_dim", "num_points", "lang_embed_dim", "boundary_rows"}) {
    auto v = enc.integer(key, 1, 1 << 20);
    if (v) require(v.value() >= 1 && v.value() <= (1 << 20), "integer() range");
    else require_config_error(v.error());
  }
  for (const char* key : {"do_crop", "do_hand_crop", "hand_frame"}) {
    auto b = enc.boolean_or(key, true);
    if (!b) require_config_error(b.error());
  }
  auto mode = enc.choice("downsample_mode", {"feat", "pos", "none"});
  if (mode) require(mode.value() == "feat" || mode.value() == "pos" || mode.value() == "none", "choice() result");
  else require_config_error(mode.error());
  auto size = enc.integers("image_size", 4, 1 << 14);
  if (size) {
    for (std::int64_t v : size.value()) require(v >= 4 && v <= (1 << 14), "integers() range");
  } else {
    require_config_error(size.error());
  }
  if (auto cams = enc.json().find("cameras"); cams && cams->is_array())
    for (const io::JsonValue& cam : cams->items())
      if (cam.is_object()) {
        model::ConfigReader r(cam, enc.path() + ".cameras[]");
        for (const char* key : {"name", "rgb_key", "depth_key"})
          if (auto s = r.string(key); !s) require_config_error(s.error());
      }
}

// The whole encoder's reader (EncoderConfig::read, include/adapt3r/encoder/adapt3r_encoder.hpp).
void check_encoder_config(const model::ConfigReader& root) {
  auto cfg = encoder::EncoderConfig::read(root);
  if (!cfg) return require_config_error(cfg.error());
  const auto& c = cfg.value();
  require(c.hidden_dim >= 1 && c.hidden_dim <= (1 << 14), "EncoderConfig hidden_dim range");
  require(c.num_points >= 1 && c.num_points <= (1 << 20), "EncoderConfig num_points range");
  require(c.height >= 8 && c.width >= 8 && c.height % 4 == 0 && c.width % 4 == 0, "EncoderConfig image size");
  require(c.n_cam() >= 1, "EncoderConfig has a camera");
  std::ptrdiff_t lowdim = 0;
  for (const auto& kv : c.lowdim) {
    require(kv.second >= 1, "EncoderConfig lowdim widths positive");
    lowdim += kv.second;
  }
  require(lowdim == c.lowdim_dim, "EncoderConfig lowdim_dim is the sum of the widths");
  require(!(c.do_pos && c.nerf) || c.hidden_dim % 6 == 0, "NeRF width is a multiple of 6");
  require(c.downsample != encoder::DownsampleMode::none || c.num_points == c.cloud_points(),
          "downsample none keeps every point");
  require(c.extractor.hidden_dim % c.extractor.num_heads == 0, "EncoderConfig extractor heads divide hidden_dim");
  require(c.boundary_rows >= 1, "EncoderConfig boundary_rows >= 1");
}

void check_root(const model::ConfigReader& root) {
  check_encoder_config(root);
  auto enc = root.object("encoder");
  if (enc) check_encoder(enc.value());
  else require_config_error(enc.error());
  for (const char* section : {"head", "normalizer", "policy"}) {
    auto s = root.object(section);
    if (!s) {
      require_config_error(s.error());
      continue;
    }
    for (const char* key : {"chunk_size", "action_dim", "embed_dim", "action_horizon"})
      if (auto v = s.value().integer(key, 1, 1 << 16); !v) require_config_error(v.error());
    if (auto v = s.value().number("output_min"); v) require(std::isfinite(v.value()), "number() finite");
    if (auto v = s.value().strings("keys"); !v) require_config_error(v.error());
    if (auto v = s.value().boolean("temporal_agg"); !v) require_config_error(v.error());
  }
  auto weights = root.choice("weights", {"raw", "ema"});
  if (!weights) require_config_error(weights.error());
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  // The config as the model file carries it: a metadata string next to the format version.
  io::SafetensorsWriter writer;
  const bool utf8 = io::is_valid_utf8(text);
  require(writer.set_metadata(model::kFormatVersionKey, "1").ok(), "set format version");
  if (utf8) {
    require(writer.set_metadata(model::kConfigKey, text).ok(), "set_metadata of valid UTF-8");
    const std::vector<std::byte> file = writer.serialize();
    auto st = io::Safetensors::parse(Span<const std::byte>(file.data(), file.size()));
    require(st.ok(), "writer output parses");
    auto ws = model::WeightStore::from(std::move(st).value());
    if (ws) {
      check_root(ws.value().config());
    } else {
      require_config_error(ws.error());
    }
  }
  // The readers on the JSON directly as well (invalid UTF-8 must be a parse error, not UB).
  auto json = io::parse_json(std::string_view(text));
  if (!json) {
    require(!json.error().message.empty(), "parse error message");
    return 0;
  }
  if (json.value().is_object()) {
    check_root(model::ConfigReader(json.value(), ""));
    // A bare encoder object (the readers' own input) too.
    check_encoder(model::ConfigReader(json.value(), "encoder"));
  }
  return 0;
}
