// SPDX-License-Identifier: MIT
// libFuzzer target: arbitrary bytes as the `adapt3r.config` JSON of a model file, through
// WeightStore::from and every configuration reader: the encoder's, the heads' (ACT, BAKU, DP with
// its UNet and DDIM scheduler), the Normalizer's and the Policy's.
// Invariants beyond "no crash, no UB": a rejected config is an invalid_config (or unsupported)
// error with a message; an accepted one holds the values the readers promise (positive sizes in
// their documented ranges, num_heads | hidden_dim, in_channels = point_feature_channels, DP chunk
// a multiple of 2^(levels-1), ...). Loaders run on a store without tensors, so a config they
// accept ends in tensor_not_found, never in an allocation of the claimed size.
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "adapt3r/encoder/adapt3r_encoder.hpp"
#include "adapt3r/encoder/attention_extractor.hpp"
#include "adapt3r/encoder/mlp_proj.hpp"
#include "adapt3r/encoder/task_encoder.hpp"
#include "adapt3r/heads/act.hpp"
#include "adapt3r/heads/baku.hpp"
#include "adapt3r/heads/ddim.hpp"
#include "adapt3r/heads/diffusion_policy.hpp"
#include "adapt3r/heads/unet1d.hpp"
#include "adapt3r/io/json.hpp"
#include "adapt3r/io/safetensors.hpp"
#include "adapt3r/io/safetensors_writer.hpp"
#include "adapt3r/model/config_reader.hpp"
#include "adapt3r/model/normalizer.hpp"
#include "adapt3r/model/weight_store.hpp"
#include "adapt3r/policy/policy.hpp"
#include "fuzz_support.hpp"

using namespace adapt3r;
using adapt3r_fuzz::require;

namespace {

void require_config_error(const Error& e) {
  require(e.code == ErrorCode::invalid_config || e.code == ErrorCode::unsupported,
          "config error code");
  require(!e.message.empty(), "config error message");
}

// A store without tensors and with an empty configuration (the heads' loaders read their config
// from the reader they are given, the store only serves tensors).
model::WeightStore& empty_store() {
  static model::WeightStore* store = [] {
    io::SafetensorsWriter w;
    require(w.set_metadata(model::kFormatVersionKey, "1").ok() &&
                w.set_metadata(model::kConfigKey, "{}").ok(),
            "empty store metadata");
    static const std::vector<std::byte> file = w.serialize();
    auto st = io::Safetensors::parse(Span<const std::byte>(file.data(), file.size()));
    require(st.ok(), "empty store parses");
    auto ws = model::WeightStore::from(std::move(st).value());
    require(ws.ok(), "empty store opens");
    return new model::WeightStore(std::move(ws).value());
  }();
  return *store;
}

// A loader on a store that holds no tensor: past its configuration checks it must ask for a tensor.
void require_config_or_missing(const Error& e) {
  if (e.code == ErrorCode::tensor_not_found)
    return require(!e.message.empty(), "tensor_not_found message");
  require_config_error(e);
}

bool in(std::int64_t v, std::int64_t lo, std::int64_t hi) { return v >= lo && v <= hi; }

void check_act(const model::ConfigReader& head) {
  auto cfg = heads::ActConfig::read(head);
  if (!cfg) return require_config_error(cfg.error());
  const auto& c = cfg.value();
  for (std::ptrdiff_t v : {c.chunk_size, c.action_dim, c.embed_dim, c.n_heads, c.enc_layers,
                           c.dec_layers, c.dim_feedforward, c.latent_dim})
    require(in(v, 1, 1 << 16), "ActConfig sizes in [1, 2^16]");
  require(c.embed_dim % c.n_heads == 0, "ActConfig n_heads divides embed_dim");
}

void check_baku(const model::ConfigReader& head) {
  auto cfg = heads::BakuConfig::read(head);
  if (!cfg) return require_config_error(cfg.error());
  const auto& c = cfg.value();
  for (std::ptrdiff_t v : {c.chunk_size, c.action_dim, c.embed_dim, c.hidden_dim, c.n_layer,
                           c.n_head, c.block_size, c.head_hidden_size, c.head_num_layers})
    require(in(v, 1, 1 << 16), "BakuConfig sizes in [1, 2^16]");
  require(c.hidden_dim % c.n_head == 0, "BakuConfig n_head divides hidden_dim");
  require(c.block_size >= 4, "BakuConfig block_size holds the 4 tokens");
}

// DdimConfig::read, then DdimScheduler::create on what it accepts (timesteps in range, decreasing).
void check_ddim(const model::ConfigReader& head) {
  auto cfg = heads::DdimConfig::read(head);
  if (!cfg) return require_config_error(cfg.error());
  const auto& c = cfg.value();
  // Bounded (literals, so loosening the reader fails here): load builds the scheduler's tables of
  // num_train_timesteps before it reads a tensor (regressions/config/ddim_2^20_*).
  require(in(c.num_train_timesteps, 1, 1 << 14), "DdimConfig num_train_timesteps in [1, 2^14]");
  require(in(c.num_inference_steps, 1, std::min(c.num_train_timesteps, 1 << 10)),
          "DdimConfig 1 <= num_inference_steps <= min(num_train_timesteps, 2^10)");
  require(std::isfinite(c.clip_sample_range) && c.clip_sample_range > 0,
          "DdimConfig clip_sample_range finite, > 0");
  require(in(c.steps_offset, 0, 1 << 20), "DdimConfig steps_offset in [0, 2^20]");
  auto s = heads::DdimScheduler<float>::create(c);
  if (!s) return require_config_error(s.error());
  const auto t = s.value().timesteps();
  require(static_cast<int>(t.size()) == c.num_inference_steps,
          "DdimScheduler has num_inference_steps timesteps");
  for (std::size_t j = 0; j < t.size(); ++j) {
    require(t[j] >= 0 && t[j] < c.num_train_timesteps,
            "DdimScheduler timestep in [0, num_train_timesteps)");
    require(j == 0 || t[j] < t[j - 1], "DdimScheduler timesteps decrease");
    require(std::isfinite(s.value().alpha_cumprod(t[j])), "DdimScheduler alpha_cumprod finite");
  }
}

// The DP head's loader and, with the same fields, the UNet's own checks (both reach their first
// tensor only with a configuration the UNet can run).
void check_dp(model::WeightStore& ws, const model::ConfigReader& head) {
  auto dp = heads::DiffusionPolicyHead<float>::load(ws, head);
  require(!dp, "DiffusionPolicyHead::load without tensors fails");
  require_config_or_missing(dp.error());
  heads::Unet1dConfig u;
  auto chunk = head.integer("chunk_size", 1, 1 << 16);
  auto action = head.integer("action_dim", 1, 1 << 16);
  auto dims = head.integers("down_dims", 1, 1 << 16);
  auto kernel = head.integer_or("kernel_size", 3, 1, 63);
  auto groups = head.integer_or("n_groups", 8, 1, 1 << 16);
  auto dsed = head.integer("diffusion_step_embed_dim", 4, 1 << 16);
  auto gcd = head.integer("global_cond_dim", 2, 1 << 17);
  if (!chunk || !action || !dims || !kernel || !groups || !dsed || !gcd) {
    require(dp.error().code != ErrorCode::tensor_not_found,
            "DP loader rejects what its fields' reads reject");
    return;
  }
  u.horizon = static_cast<std::ptrdiff_t>(chunk.value());
  u.input_dim = static_cast<std::ptrdiff_t>(action.value());
  u.down_dims.assign(dims.value().begin(), dims.value().end());
  u.kernel_size = static_cast<std::ptrdiff_t>(kernel.value());
  u.n_groups = static_cast<std::ptrdiff_t>(groups.value());
  u.step_embed_dim = static_cast<std::ptrdiff_t>(dsed.value());
  u.global_cond_dim = static_cast<std::ptrdiff_t>(gcd.value());
  auto unet = heads::ConditionalUnet1D<float>::load(ws, u);
  require(!unet, "ConditionalUnet1D::load without tensors fails");
  require_config_or_missing(unet.error());
  if (dp.error().code != ErrorCode::tensor_not_found ||
      unet.error().code != ErrorCode::tensor_not_found)
    return;
  // Both accepted the configuration: it is one the UNet runs.
  const auto levels = static_cast<std::ptrdiff_t>(u.down_dims.size());
  require(levels >= 1 && levels <= 16, "DP down_dims has 1..16 levels");
  require(u.horizon % (std::ptrdiff_t(1) << (levels - 1)) == 0,
          "DP chunk_size a multiple of 2^(levels-1)");
  require(u.kernel_size % 2 == 1 && u.step_embed_dim % 2 == 0,
          "DP odd kernel, even step embedding");
  for (std::ptrdiff_t d : u.down_dims)
    require(d % u.n_groups == 0, "DP n_groups divides every down_dim");
  auto embed = head.integer("embed_dim", 1, 1 << 16);
  require(embed.ok() && gcd.value() > embed.value(), "DP global_cond_dim exceeds embed_dim");
}

void check_normalizer(model::WeightStore& ws, const model::ConfigReader& root) {
  auto enc = encoder::EncoderConfig::read(root);
  auto pol = policy::PolicyConfig::read(root);
  std::vector<std::pair<std::string, std::ptrdiff_t>> lowdim;
  std::ptrdiff_t chunk = 4, action_dim = 7;
  if (enc) lowdim = enc.value().lowdim;
  if (pol) {
    chunk = pol.value().chunk_size;
    action_dim = pol.value().action_dim;
  }
  auto low = encoder::ProprioNormalizer<float>::load(ws, root, lowdim);
  if (!low) return require_config_or_missing(low.error());
  auto act = policy::ActionNormalizer<float>::load(ws, root, chunk, action_dim);
  if (!act) return require_config_or_missing(act.error());
  // Limits mode needs at least the action limits: without tensors only identity loads.
  require(act.value().mode() == model::NormalizerMode::identity,
          "a normalizer without tensors loads only in identity mode");
}

// `ws` holds no tensor; `policy`: its config is `root`, so Policy::load reads the same fields.
void check_heads(model::WeightStore& ws, const model::ConfigReader& root, bool policy) {
  check_normalizer(ws, root);
  auto head = root.object("head");
  if (!head) return require_config_error(head.error());
  auto type = head.value().choice("type", {"act", "baku", "diffusion_policy"});
  if (!type) require_config_error(type.error());
  // Every reader on every head object: a reader must reject another head's type, not misread it.
  check_act(head.value());
  check_baku(head.value());
  check_ddim(head.value());
  check_dp(ws, head.value());
  if (!policy) return;
  auto p = policy::Policy<float>::load(ws);
  require(!p, "Policy::load without tensors fails");
  require_config_or_missing(p.error());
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
    require(channels.ok() && c.in_channels == channels.value(),
            "extractor in_channels = point_feature_channels");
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
    require(c.num_layers == 1 || (c.hidden_size >= 1 && c.hidden_size <= (1 << 16)),
            "MLPProj hidden_size");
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
    if (v)
      require(v.value() >= 1 && v.value() <= (1 << 20), "integer() range");
    else
      require_config_error(v.error());
  }
  for (const char* key : {"do_crop", "do_hand_crop", "hand_frame"}) {
    auto b = enc.boolean_or(key, true);
    if (!b) require_config_error(b.error());
  }
  auto mode = enc.choice("downsample_mode", {"feat", "pos", "none"});
  if (mode)
    require(mode.value() == "feat" || mode.value() == "pos" || mode.value() == "none",
            "choice() result");
  else
    require_config_error(mode.error());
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
  require(c.height >= 8 && c.width >= 8 && c.height % 4 == 0 && c.width % 4 == 0,
          "EncoderConfig image size");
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
  require(c.extractor.hidden_dim % c.extractor.num_heads == 0,
          "EncoderConfig extractor heads divide hidden_dim");
  require(c.boundary_rows >= 1, "EncoderConfig boundary_rows >= 1");
}

void check_root(const model::ConfigReader& root, model::WeightStore& ws, bool policy) {
  check_encoder_config(root);
  check_heads(ws, root, policy);
  auto enc = root.object("encoder");
  if (enc)
    check_encoder(enc.value());
  else
    require_config_error(enc.error());
  for (const char* section : {"head", "normalizer", "policy"}) {
    auto s = root.object(section);
    if (!s) {
      require_config_error(s.error());
      continue;
    }
    for (const char* key : {"chunk_size", "action_dim", "embed_dim", "action_horizon"})
      if (auto v = s.value().integer(key, 1, 1 << 16); !v) require_config_error(v.error());
    if (auto v = s.value().number("output_min"); v)
      require(std::isfinite(v.value()), "number() finite");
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
      check_root(ws.value().config(), ws.value(), true);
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
    check_root(model::ConfigReader(json.value(), ""), empty_store(), false);
    // A bare encoder object (the readers' own input) too.
    check_encoder(model::ConfigReader(json.value(), "encoder"));
  }
  return 0;
}
