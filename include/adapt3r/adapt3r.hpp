// SPDX-License-Identifier: MIT
// Umbrella header: includes every public adapt3r header and nothing else.
// (tests/cmake/check_umbrella.cmake fails the build if a public header is missing here.)
#pragma once

// core
#include "adapt3r/config.hpp"
#include "adapt3r/core/finite.hpp"
#include "adapt3r/core/float16.hpp"
#include "adapt3r/core/index.hpp"
#include "adapt3r/core/result.hpp"
#include "adapt3r/core/span.hpp"
#include "adapt3r/core/status.hpp"
#include "adapt3r/version.hpp"

// io
#include "adapt3r/io/dtype.hpp"
#include "adapt3r/io/json.hpp"
#include "adapt3r/io/safetensors.hpp"
#include "adapt3r/io/safetensors_writer.hpp"

// model files
#include "adapt3r/model/config_reader.hpp"
#include "adapt3r/model/demo_model.hpp"
#include "adapt3r/model/normalizer.hpp"
#include "adapt3r/model/torch_modules.hpp"
#include "adapt3r/model/weight_store.hpp"

// camera and geometry
#include "adapt3r/camera/color.hpp"
#include "adapt3r/camera/depth.hpp"
#include "adapt3r/camera/distortion.hpp"
#include "adapt3r/camera/division.hpp"
#include "adapt3r/camera/pinhole.hpp"
#include "adapt3r/camera/sensor_frame.hpp"
#include "adapt3r/geometry/crop.hpp"
#include "adapt3r/geometry/deproject.hpp"
#include "adapt3r/geometry/fourier.hpp"
#include "adapt3r/geometry/resize.hpp"
#include "adapt3r/geometry/rigid_transform.hpp"
#include "adapt3r/observation/observation.hpp"

// sampling
#include "adapt3r/sampling/farthest_point_sampler.hpp"
#include "adapt3r/sampling/fps_batch.hpp"
#include "adapt3r/sampling/metrics.hpp"
#include "adapt3r/sampling/point_view.hpp"

// 2D backbone
#include "adapt3r/backbone/feature_pyramid.hpp"
#include "adapt3r/backbone/input_normalization.hpp"
#include "adapt3r/backbone/resnet_layer1.hpp"

// encoder: the whole Adapt3R encoder, attention pooling and small parts
#include "adapt3r/encoder/adapt3r_encoder.hpp"
#include "adapt3r/encoder/attention_extractor.hpp"
#include "adapt3r/encoder/encoder_config.hpp"
#include "adapt3r/encoder/encoder_workspace.hpp"
#include "adapt3r/encoder/lang_proj.hpp"
#include "adapt3r/encoder/mlp_proj.hpp"
#include "adapt3r/encoder/point_rgb.hpp"
#include "adapt3r/encoder/proprio_normalizer.hpp"
#include "adapt3r/encoder/task_encoder.hpp"

// action heads (ACT, BAKU) and temporal aggregation
#include "adapt3r/heads/act.hpp"
#include "adapt3r/heads/baku.hpp"
#include "adapt3r/heads/head_inputs.hpp"
#include "adapt3r/policy/temporal_aggregation.hpp"

// Diffusion Policy head: ConditionalUnet1D, DDIM, seeded noise
#include "adapt3r/heads/ddim.hpp"
#include "adapt3r/heads/diffusion_policy.hpp"
#include "adapt3r/heads/unet1d.hpp"

// the policy: encoder + head + normalizer + temporal aggregation
#include "adapt3r/policy/action_normalizer.hpp"
#include "adapt3r/policy/noise.hpp"
#include "adapt3r/policy/policy.hpp"
#include "adapt3r/policy/policy_config.hpp"
#include "adapt3r/policy/rotation_6d.hpp"

// pictures of what the encoder attends to (PNG files: interop/stb_png.hpp, adapt3r::png)
#include "adapt3r/viz/attention_overlay.hpp"
#include "adapt3r/viz/colormap.hpp"
#include "adapt3r/viz/point_cloud_ply.hpp"

// compute and nn
#include "adapt3r/compute/gemm.hpp"
#include "adapt3r/compute/streamed_gemm.hpp"
#include "adapt3r/compute/thread_pool.hpp"
#include "adapt3r/compute/workspace.hpp"
#include "adapt3r/nn/activations.hpp"
#include "adapt3r/nn/attention.hpp"
#include "adapt3r/nn/conv.hpp"
#include "adapt3r/nn/embedding.hpp"
#include "adapt3r/nn/feature_layout.hpp"
#include "adapt3r/nn/linear.hpp"
#include "adapt3r/nn/norms.hpp"
#include "adapt3r/nn/pooling.hpp"
#include "adapt3r/nn/softmax.hpp"
