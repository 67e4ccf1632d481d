// SPDX-License-Identifier: MIT
// The encoder's configuration: the architecture read from a model file's adapt3r.config
// (EncoderConfig), the observation layout it implies (observation_spec) and the conventions the
// file does not fix (EncoderOptions).
#pragma once

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "adapt3r/backbone/resnet_layer1.hpp"
#include "adapt3r/camera/division.hpp"
#include "adapt3r/core/index.hpp"
#include "adapt3r/core/result.hpp"
#include "adapt3r/encoder/attention_extractor.hpp"
#include "adapt3r/encoder/mlp_proj.hpp"
#include "adapt3r/encoder/task_encoder.hpp"
#include "adapt3r/geometry/fourier.hpp"
#include "adapt3r/io/json.hpp"
#include "adapt3r/model/config_reader.hpp"
#include "adapt3r/observation/observation.hpp"
#include "adapt3r/sampling/farthest_point_sampler.hpp"

namespace adapt3r::encoder {

/// The `source` the exporter writes for checkpoints of the authors' code: it switches on the
/// fp16 deprojection those checkpoints were trained with (docs/model_format.md §3.1).
inline constexpr const char* kAuthorsSource = "pairlab/Adapt3R@9563f06";

/// `downsample_mode`: FPS on the first 30 FPN channels, on the (hand-frame) positions, or none.
enum class DownsampleMode { feat, pos, none };

/// The architecture, read from the `encoder` object of adapt3r.config (docs/model_format.md §3.2).
struct EncoderConfig {
  using Index = std::ptrdiff_t;
  /// FPS in feature space uses this many leading FPN channels (hard-coded in the reference).
  static constexpr Index kFpsFeatureChannels = 30;

  bool fp16 = true;  ///< the reference's fp16 deprojection (source == kAuthorsSource)
  Index hidden_dim = 60, num_points = 512;
  DownsampleMode downsample = DownsampleMode::feat;
  bool do_crop = true, do_hand_crop = true, hand_frame = true, nerf = true;
  bool do_image = true, do_lang = true, do_pos = true;
  bool do_rgb =
      false;  ///< 3 more per-point channels after language: the point's colour (point_rgb.hpp)
  /// `backbone_type` (+ `clip_model` for CLIP: RN50 and RN101 compute the same, configs.md §4.2).
  backbone::BackboneType backbone = backbone::BackboneType::clip;
  std::vector<std::string> cameras;
  Index height = 128, width = 128;
  std::vector<std::pair<std::string, Index>> lowdim;  ///< proprio keys and widths, config order
  Index lowdim_dim = 0;                               ///< Σ widths
  Index boundary_rows = 1;
  TaskEncoderConfig task;
  AttentionExtractorConfig extractor;
  MLPProjConfig lowdim_encoder;

  [[nodiscard]] Index n_cam() const noexcept { return static_cast<Index>(cameras.size()); }
  [[nodiscard]] Index feature_height() const noexcept { return height / 4; }
  [[nodiscard]] Index feature_width() const noexcept { return width / 4; }
  /// N: points before downsampling (every feature cell of every camera).
  [[nodiscard]] Index cloud_points() const noexcept {
    return n_cam() * feature_height() * feature_width();
  }
  [[nodiscard]] Index fps_dims() const noexcept {
    return downsample == DownsampleMode::feat ? std::min(kFpsFeatureChannels, hidden_dim) : 3;
  }
  [[nodiscard]] Index pos_channels() const noexcept { return do_pos ? (nerf ? hidden_dim : 3) : 0; }

  /// Reads the root of adapt3r.config. Errors name the field; configurations the runtime does
  /// not implement (feature-space FPS without image features) are `unsupported`.
  [[nodiscard]] static Result<EncoderConfig> read(const model::ConfigReader& root) {
    EncoderConfig c;
    ADAPT3R_TRY(auto source, root.string("source"));
    c.fp16 = source == kAuthorsSource;
    ADAPT3R_TRY(auto er, root.object("encoder"));
    const model::ConfigReader& e = er;
    ADAPT3R_RETURN_IF_ERROR(e.choice("type", {"adapt3r"}));
    ADAPT3R_TRY(auto D, e.integer("hidden_dim", 1, 1 << 14));
    c.hidden_dim = static_cast<std::ptrdiff_t>(D);
    ADAPT3R_TRY(auto M, e.integer("num_points", 1, 1 << 20));
    c.num_points = static_cast<std::ptrdiff_t>(M);
    ADAPT3R_TRY(auto mode, e.choice("downsample_mode", {"feat", "pos", "none"}));
    c.downsample = mode == "feat"  ? DownsampleMode::feat
                   : mode == "pos" ? DownsampleMode::pos
                                   : DownsampleMode::none;
    for (auto [key, out] : {std::pair<const char*, bool*>{"do_crop", &c.do_crop},
                            {"do_hand_crop", &c.do_hand_crop},
                            {"hand_frame", &c.hand_frame},
                            {"do_image", &c.do_image},
                            {"do_lang", &c.do_lang},
                            {"do_pos", &c.do_pos}}) {
      ADAPT3R_TRY(*out, e.boolean(key));
    }
    ADAPT3R_TRY(c.do_rgb, e.boolean("do_rgb"));
    ADAPT3R_TRY(auto bb, e.choice("backbone_type", {"clip", "resnet50", "resnet18"}));
    c.backbone = bb == "clip"       ? backbone::BackboneType::clip
                 : bb == "resnet50" ? backbone::BackboneType::resnet50
                                    : backbone::BackboneType::resnet18;
    if (c.backbone == backbone::BackboneType::clip)
      ADAPT3R_RETURN_IF_ERROR(e.choice("clip_model", {"RN50", "RN101"}));
    ADAPT3R_TRY(auto proj, e.choice("xyz_proj_type", {"nerf", "none"}));
    c.nerf = proj == "nerf";
    if (c.do_pos && c.nerf && c.hidden_dim % 6 != 0)
      return e.invalid("hidden_dim", "must be a multiple of 6 with the NeRF encoding (got " +
                                         std::to_string(c.hidden_dim) + ")");
    if (c.downsample == DownsampleMode::feat && !c.do_image)
      return e.unsupported("downsample_mode",
                           "is feat, which needs image features (do_image is false)");

    const io::JsonValue* cams = e.json().find("cameras");
    if (cams == nullptr || !cams->is_array() || cams->items().empty())
      return e.invalid("cameras", "must be a non-empty array of {\"name\", ...} objects");
    for (std::size_t i = 0; i < cams->items().size(); ++i) {
      const io::JsonValue& item = cams->items()[i];
      if (!item.is_object())
        return e.invalid("cameras", "[" + std::to_string(i) + "] must be an object");
      ADAPT3R_TRY(auto name,
                  model::ConfigReader(item, e.path() + ".cameras[" + std::to_string(i) + "]")
                      .string("name"));
      c.cameras.push_back(name);
    }
    ADAPT3R_TRY(auto size, e.integers("image_size", 8, 1 << 14));
    if (size.size() != 2 || size[0] % 4 != 0 || size[1] % 4 != 0)
      return e.invalid("image_size", "must be [H, W], both multiples of 4 and at least 8");
    c.height = static_cast<std::ptrdiff_t>(size[0]);
    c.width = static_cast<std::ptrdiff_t>(size[1]);
    if (c.downsample == DownsampleMode::none && c.num_points != c.cloud_points())
      return e.invalid("num_points",
                       "must equal cameras·(H/4)·(W/4) = " + std::to_string(c.cloud_points()) +
                           " with downsample_mode none (the reference's broadcast needs it)");

    const io::JsonValue* lowdim = e.json().find("lowdim");
    if (lowdim == nullptr || !lowdim->is_array())
      return e.invalid("lowdim", "must be an array of {\"key\", \"dim\"}");
    for (std::size_t i = 0; i < lowdim->items().size(); ++i) {
      const io::JsonValue& item = lowdim->items()[i];
      if (!item.is_object())
        return e.invalid("lowdim", "[" + std::to_string(i) + "] must be an object");
      model::ConfigReader r(item, e.path() + ".lowdim[" + std::to_string(i) + "]");
      ADAPT3R_TRY(auto key, r.string("key"));
      ADAPT3R_TRY(auto dim, r.integer("dim", 1, 1 << 16));
      c.lowdim.emplace_back(key, dim);
      c.lowdim_dim += static_cast<std::ptrdiff_t>(dim);
    }
    ADAPT3R_TRY(auto rows, e.integer_or("boundary_rows", 1, 1, 1 << 20));
    c.boundary_rows = static_cast<std::ptrdiff_t>(rows);
    ADAPT3R_TRY(c.task, TaskEncoderConfig::read(e));
    ADAPT3R_TRY(c.extractor, AttentionExtractorConfig::read(e));
    ADAPT3R_TRY(c.lowdim_encoder, MLPProjConfig::read(e));
    return c;
  }
};

/// The observation layout a model needs (its cameras, image size, proprio keys, task input), for
/// read_observation / load_observation.
[[nodiscard]] inline ObservationSpec observation_spec(const EncoderConfig& c) {
  ObservationSpec s;
  s.n_cam = to_size(c.n_cam());
  s.height = to_size(c.height);
  s.width = to_size(c.width);
  for (const auto& [key, dim] : c.lowdim) s.proprio.push_back({key, to_size(dim)});
  s.require_task_emb = c.task.type == TaskInput::vector;
  s.task_emb_dim = to_size(c.task.input_dim);
  return s;
}

/// Whose arithmetic the encoder reproduces where PyTorch's CPU and CUDA kernels differ: the CPU's
/// (the default, what the parity fixtures check) or CUDA's, which the authors evaluate on
/// (`cuda:0`): use it to reproduce a CUDA evaluation of the same checkpoint, e.g. to compare with
/// the authors' evaluation logs.
enum class Arithmetic : std::uint8_t { cpu, cuda };

[[nodiscard]] constexpr const char* to_string(Arithmetic a) noexcept {
  return a == Arithmetic::cuda ? "cuda" : "cpu";
}
/// "cpu" or "cuda"; anything else is nullopt.
[[nodiscard]] inline std::optional<Arithmetic> parse_arithmetic(std::string_view s) noexcept {
  if (s == "cpu") return Arithmetic::cpu;
  if (s == "cuda") return Arithmetic::cuda;
  return std::nullopt;
}

/// Conventions the model file does not fix (every default is the reference's CPU behaviour).
struct EncoderOptions {
  /// u8 → [0, 1]: true division (PyTorch CPU) or the reciprocal product (CUDA).
  DivisionMode rgb_division = DivisionMode::true_division;
  /// mm → m for u16 depth, likewise.
  DivisionMode depth_division = DivisionMode::true_division;
  /// Which of equally far points FPS picks: DGL's CPU kernel (default) or its CUDA kernel.
  sampling::TieRule fps_tie_rule = sampling::TieRule::lowest_index;
  /// fp16 deprojection: as the model file's `source` says, or forced on / off.
  enum class Fp16 { from_model, on, off } fp16 = Fp16::from_model;
  /// Positional encoding: the reference's (no π, default) or the paper's.
  FourierVariant fourier = FourierVariant::reference;

  /// The options of one device's arithmetic, everything else default. cuda: the u8 colour and
  /// u16 depth divisions as PyTorch CUDA's reciprocal product (x · fp32(1/255), x · fp32(1/1000))
  /// and FPS ties broken as DGL's CUDA kernel does (TieRule::cuda_blocks).
  [[nodiscard]] static EncoderOptions for_arithmetic(Arithmetic a) noexcept {
    EncoderOptions o;
    if (a == Arithmetic::cuda) {
      o.rgb_division = o.depth_division = DivisionMode::reciprocal_product;
      o.fps_tie_rule = sampling::TieRule::cuda_blocks;
    }
    return o;
  }
};

}  // namespace adapt3r::encoder
