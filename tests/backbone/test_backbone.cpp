// SPDX-License-Identifier: MIT
// backbone/: each backbone's stem + layer1 (CLIP RN50; torchvision's resnet50 and the authors'
// Bottleneck "resnet18") and the one-level FPN match PyTorch (tools/fixtures/backbone.py).
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "adapt3r/backbone/feature_pyramid.hpp"
#include "adapt3r/backbone/input_normalization.hpp"
#include "adapt3r/backbone/resnet_layer1.hpp"
#include "adapt3r/compute/workspace.hpp"
#include "adapt3r/io/safetensors.hpp"
#include "adapt3r/model/weight_store.hpp"
#include "adapt3r/nn/feature_layout.hpp"
#include "support/allocation_counter.hpp"

using adapt3r::Span;

namespace {

using adapt3r::backbone::BackboneType;

// One fixture per backbone: its weights, two small cameras and one 128x128 camera.
struct Case {
  const char* file;
  BackboneType type;
  std::ptrdiff_t small_h, small_w;
};
constexpr Case kCases[] = {
    {"clip_rn50_layer1_fpn", BackboneType::clip, 32, 32},
    {"resnet50_layer1_fpn", BackboneType::resnet50, 32, 48},
    {"resnet18_layer1_fpn", BackboneType::resnet18, 32, 48},
};

adapt3r::model::WeightStore fixture(const Case& c = kCases[0]) {
  auto st = adapt3r::io::Safetensors::open(std::string(ADAPT3R_TEST_DATA_DIR "/backbone/") +
                                           c.file + ".safetensors");
  REQUIRE_MESSAGE(st.ok(), (st.ok() ? "" : st.error().what()));
  return adapt3r::model::WeightStore::tensors_only(std::move(st).value());
}

template <class T>
std::vector<T> tensor(const adapt3r::model::WeightStore& ws, const std::string& name) {
  const auto* t = ws.file().find(name);
  REQUIRE_MESSAGE(t, name);
  auto v = adapt3r::io::read_vector<T>(*t);
  REQUIRE(v.ok());
  return std::move(v).value();
}

// Max |a - b| relative to max |b| (the output's scale).
template <class A, class B>
double rel_error(const std::vector<A>& a, const std::vector<B>& b) {
  REQUIRE(a.size() == b.size());
  double err = 0, scale = 0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    err = std::max(err, std::abs(static_cast<double>(a[i]) - static_cast<double>(b[i])));
    scale = std::max(scale, std::abs(static_cast<double>(b[i])));
  }
  return err / scale;
}

// Runs f(case, its file name, its fixture) for each backbone, the name captured for failures.
template <class F>
void for_each_case(F&& f) {
  for (const Case& k : kCases) {
    const std::string name = k.file;
    CAPTURE(name);
    auto ws = fixture(k);
    f(k, name, ws);
  }
}

struct Net {
  adapt3r::backbone::ResNetLayer1<float> resnet;
  adapt3r::backbone::FeaturePyramid<float> fpn;
};

template <class Scalar>
void run_case(adapt3r::model::WeightStore& ws, BackboneType type, const std::string& prefix,
              std::ptrdiff_t H, std::ptrdiff_t W, std::ptrdiff_t cameras,
              std::vector<Scalar>& layer1, std::vector<Scalar>& fpn_out,
              adapt3r::ThreadPool* pool = nullptr,
              adapt3r::nn::FeatureLayout layout = adapt3r::nn::FeatureLayout::planes) {
  auto resnet = adapt3r::backbone::ResNetLayer1<Scalar>::load(ws, "encoder.backbone.", type);
  REQUIRE_MESSAGE(resnet.ok(), (resnet.ok() ? "" : resnet.error().what()));
  auto fpn =
      adapt3r::backbone::FeaturePyramid<Scalar>::load(ws, "encoder.feature_pyramid.", 256, 60);
  REQUIRE_MESSAGE(fpn.ok(), (fpn.ok() ? "" : fpn.error().what()));
  const int threads = pool ? pool->threads() : 1;
  const std::ptrdiff_t h = H / 4, w = W / 4;
  auto workspace = adapt3r::Workspace::create(adapt3r::WorkspaceSize()
                                                  .max(resnet.value().workspace_size(H, W, threads))
                                                  .max(fpn.value().workspace_size(h, w, threads))
                                                  .bytes());
  REQUIRE(workspace.ok());
  const adapt3r::Span<std::byte> memory = workspace.value().memory();
  const auto rgb = tensor<std::uint8_t>(ws, prefix + ".rgb");
  std::vector<Scalar> x(static_cast<std::size_t>(3 * H * W));
  layer1.assign(static_cast<std::size_t>(cameras * 256 * h * w), Scalar(0));
  fpn_out.assign(static_cast<std::size_t>(cameras * 60 * h * w), Scalar(0));
  for (std::ptrdiff_t c = 0; c < cameras; ++c) {
    const auto n = static_cast<std::size_t>(3 * H * W);
    REQUIRE(adapt3r::backbone::normalize_input<Scalar>(
                Span<const std::uint8_t>(rgb.data() + static_cast<std::size_t>(c) * n, n), H, W,
                Span<Scalar>(x.data(), x.size()),
                adapt3r::backbone::input_normalization(type)) == adapt3r::Status::ok);
    Scalar* l1 = layer1.data() + c * 256 * h * w;
    const long allocations = adapt3r::test::allocation_count();
    resnet.value().forward(x.data(), H, W, l1, memory, pool, layout);
    fpn.value().forward(l1, h, w, fpn_out.data() + c * 60 * h * w, memory, pool, layout);
    CHECK(adapt3r::test::allocation_count() == allocations);  // the forward passes allocate nothing
  }
}

}  // namespace

TEST_CASE("normalize_input: equals PyTorch's (u8/255 - mean)/std bit for bit, per backbone") {
  for_each_case([&](const Case& k, const std::string&, adapt3r::model::WeightStore& ws) {
    const auto rgb = tensor<std::uint8_t>(ws, "small.rgb");
    const auto expected = tensor<float>(ws, "small.input_normalized");
    const std::size_t per = rgb.size() / 2;
    std::vector<float> x(per);
    std::size_t mismatches = 0;
    for (std::size_t c = 0; c < 2; ++c) {
      REQUIRE(adapt3r::backbone::normalize_input<float>(
                  Span<const std::uint8_t>(rgb.data() + c * per, per), k.small_h, k.small_w,
                  Span<float>(x.data(), x.size()),
                  adapt3r::backbone::input_normalization(k.type)) == adapt3r::Status::ok);
      for (std::size_t i = 0; i < per; ++i) mismatches += x[i] != expected[c * per + i];
    }
    CHECK(mismatches == 0);
    std::vector<float> wrong(5);
    CHECK(adapt3r::backbone::normalize_input<float>(
              Span<const std::uint8_t>(rgb.data(), per), k.small_h, k.small_w,
              Span<float>(wrong.data(), wrong.size()),
              adapt3r::backbone::input_normalization(k.type)) == adapt3r::Status::invalid_argument);
  });
}

// The small cameras in Scalar against the fixture's outputs of that precision (`suffix`).
template <class Scalar>
void check_small(adapt3r::model::WeightStore& ws, const Case& k, const char* suffix, double tol) {
  std::vector<Scalar> l1, out;
  run_case<Scalar>(ws, k.type, "small", k.small_h, k.small_w, 2, l1, out);
  const double e_l1 = rel_error(l1, tensor<Scalar>(ws, std::string("small.layer1") + suffix));
  const double e_fpn = rel_error(out, tensor<Scalar>(ws, std::string("small.fpn") + suffix));
  MESSAGE(std::string(k.file) << (sizeof(Scalar) == 4 ? " float32" : " float64")
                              << " max abs error / max abs: layer1 " << e_l1 << ", fpn " << e_fpn);
  CHECK(e_l1 <= tol);
  CHECK(e_fpn <= tol);
}

TEST_CASE(
    "backbone: stem + layer1 + FPN match PyTorch in float32 and float64 (two small cameras)") {
  for_each_case([&](const Case& k, const std::string&, adapt3r::model::WeightStore& ws) {
    check_small<float>(ws, k, "", 1e-5);
    check_small<double>(ws, k, "_f64", 1e-12);
  });
}

TEST_CASE("backbone: the reference size 128x128 matches PyTorch, on 1 and 2 threads identically") {
  for_each_case([&](const Case& k, const std::string& name, adapt3r::model::WeightStore& ws) {
    std::vector<float> l1, out, l1_2, out_2;
    run_case<float>(ws, k.type, "large", 128, 128, 1, l1, out);
    const double e = rel_error(out, tensor<float>(ws, "large.fpn"));
    MESSAGE(name << " float32 128x128 fpn max abs error / max abs: " << e);
    CHECK(e <= 1e-5);
    adapt3r::ThreadPool pool(2);
    run_case<float>(ws, k.type, "large", 128, 128, 1, l1_2, out_2, &pool);
    CHECK(out_2 == out);  // bitwise: the work split does not change any reduction order
  });
}

TEST_CASE(
    "backbone: layer1 handed to the FPN as panels holds layer1's values, and the FPN gives the "
    "same bits") {
  using adapt3r::nn::FeatureLayout;
  const std::ptrdiff_t P = adapt3r::GemmBlocking<float>::NR, C = 256, N = 32 * 32;
  for_each_case([&](const Case& k, const std::string&, adapt3r::model::WeightStore& ws) {
    std::vector<float> l1, out, l1_panels, out_panels;
    run_case<float>(ws, k.type, "large", 128, 128, 1, l1, out);
    for (int threads : {1, 2}) {
      CAPTURE(threads);
      adapt3r::ThreadPool pool(threads);
      run_case<float>(ws, k.type, "large", 128, 128, 1, l1_panels, out_panels, &pool,
                      FeatureLayout::panels);
      CHECK(out_panels == out);
      // Element (c, n) of the panels is at (n / P)·C·P + c·P + n % P (nn/feature_layout.hpp).
      std::size_t moved = 0;
      for (std::ptrdiff_t c = 0; c < C; ++c) {
        for (std::ptrdiff_t n = 0; n < N; ++n) {
          moved += l1_panels[static_cast<std::size_t>(n / P * C * P + c * P + n % P)] ==
                   l1[static_cast<std::size_t>(c * N + n)];
        }
      }
      CHECK(moved == l1.size());
    }
  });
}

TEST_CASE("backbone: features that fit no GEMM panel (36x44 in, 9x11 out) match PyTorch") {
  CHECK_FALSE(adapt3r::nn::panels_fit<float>(9 * 11));  // so every activation stays planes
  for_each_case([&](const Case& k, const std::string& name, adapt3r::model::WeightStore& ws) {
    std::vector<float> l1, out;
    run_case<float>(ws, k.type, "odd", 36, 44, 1, l1, out);
    const double e = rel_error(out, tensor<float>(ws, "odd.fpn"));
    MESSAGE(name << " float32 36x44 fpn max abs error / max abs: " << e);
    CHECK(e <= 1e-5);
  });
}

TEST_CASE("backbone: a checkpoint with a misshaped or missing tensor is rejected naming it") {
  auto ws = fixture();
  auto fpn =
      adapt3r::backbone::FeaturePyramid<float>::load(ws, "encoder.feature_pyramid.", 256, 120);
  REQUIRE_FALSE(fpn.ok());
  CHECK(fpn.error().message ==
        "tensor 'encoder.feature_pyramid.inner_blocks.0.0.weight': expected shape [120, 256, 1, "
        "1], got [60, 256, 1, 1]");
  auto resnet = adapt3r::backbone::ResNetLayer1<float>::load(ws, "encoder.other.");
  REQUIRE_FALSE(resnet.ok());
  CHECK(resnet.error().code == adapt3r::ErrorCode::tensor_not_found);
  CHECK(resnet.error().message.find("encoder.other.conv1.weight") != std::string::npos);
}

TEST_CASE("backbone: weights of another layout are rejected naming the tensor") {
  auto clip = fixture(kCases[0]);  // a CLIP stem read as a torchvision one
  auto as_resnet = adapt3r::backbone::ResNetLayer1<float>::load(clip, "encoder.backbone.",
                                                                BackboneType::resnet50);
  REQUIRE_FALSE(as_resnet.ok());
  CHECK(as_resnet.error().message ==
        "tensor 'encoder.backbone.conv1.weight': expected shape [64, 3, 7, 7], got [32, 3, 3, 3]");
  auto r18 = fixture(kCases[2]);  // two blocks read as resnet50's three
  auto as_r50 = adapt3r::backbone::ResNetLayer1<float>::load(r18, "encoder.backbone.",
                                                             BackboneType::resnet50);
  REQUIRE_FALSE(as_r50.ok());
  CHECK(as_r50.error().message.find("encoder.backbone.layer1.2.conv1.weight") != std::string::npos);
  auto r50 = fixture(kCases[1]);  // resnet50's third block is left over when read as resnet18
  REQUIRE(
      adapt3r::backbone::ResNetLayer1<float>::load(r50, "encoder.backbone.", BackboneType::resnet18)
          .ok());
  (void)adapt3r::backbone::FeaturePyramid<float>::load(r50, "encoder.feature_pyramid.", 256, 60);
  for (const char* input : {"small.", "large."}) r50.ignore_prefix(input);
  const auto used = r50.check_all_used();
  REQUIRE_FALSE(used.ok());
  CHECK(used.error().code == adapt3r::ErrorCode::unexpected_tensor);
  CHECK(used.error().message.find("encoder.backbone.layer1.2.") != std::string::npos);
}
