// SPDX-License-Identifier: MIT
// The 2D backbone per camera at the reference size (128×128 → 256×32×32 → FPN 60×32×32): stem +
// layer1, the FPN, and both, on 1 and 2 threads, for each backbone (CLIP RN50 — RN101 runs the same
// computation —, resnet50, the authors' Bottleneck "resnet18"). Weights: the parity fixtures'
// (tests/data/backbone). bench/compare_backbone.py times PyTorch on the same networks in the same run.
#include <benchmark/benchmark.h>

#include <string>
#include <vector>

#include "adapt3r/backbone/feature_pyramid.hpp"
#include "adapt3r/backbone/input_normalization.hpp"
#include "adapt3r/backbone/resnet_layer1.hpp"
#include "adapt3r/compute/thread_pool.hpp"
#include "adapt3r/compute/workspace.hpp"
#include "adapt3r/io/safetensors.hpp"
#include "adapt3r/model/weight_store.hpp"

namespace {

constexpr std::ptrdiff_t H = 128, W = 128, h = 32, w = 32, hidden = 60;

struct Backbone {
  adapt3r::backbone::ResNetLayer1<float> resnet;
  adapt3r::backbone::FeaturePyramid<float> fpn;
};

Backbone load(const char* file, adapt3r::backbone::BackboneType type) {
  auto st = adapt3r::io::Safetensors::open(std::string(ADAPT3R_BENCH_DATA_DIR "/backbone/") + file +
                                           "_layer1_fpn.safetensors");
  if (!st) std::abort();
  auto ws = adapt3r::model::WeightStore::tensors_only(std::move(st).value());
  auto r = adapt3r::backbone::ResNetLayer1<float>::load(ws, "encoder.backbone.", type);
  auto f =
      adapt3r::backbone::FeaturePyramid<float>::load(ws, "encoder.feature_pyramid.", 256, hidden);
  if (!r || !f) std::abort();
  return Backbone{std::move(r).value(), std::move(f).value()};
}

// kind: 0 = clip_rn50, 1 = resnet50, 2 = resnet18 (the fixture files' names).
const Backbone& backbone(int kind) {
  static const char* files[3] = {"clip_rn50", "resnet50", "resnet18"};
  static const adapt3r::backbone::BackboneType types[3] = {
      adapt3r::backbone::BackboneType::clip, adapt3r::backbone::BackboneType::resnet50,
      adapt3r::backbone::BackboneType::resnet18};
  static const Backbone b[3] = {load(files[0], types[0]), load(files[1], types[1]),
                                load(files[2], types[2])};
  return b[kind];
}

// stage: 0 = stem + layer1, 1 = FPN, 2 = normalisation + stem + layer1 + FPN (the encoder's
// work per camera), 3 = stem + layer1 + FPN from the normalised image (the ORT graph's work).
void BM_backbone(benchmark::State& state) {
  const int stage = static_cast<int>(state.range(0));
  const int threads = static_cast<int>(state.range(1));
  const Backbone& b = backbone(static_cast<int>(state.range(2)));
  adapt3r::ThreadPool pool(threads);
  auto workspace = adapt3r::Workspace::create(adapt3r::WorkspaceSize()
                                                  .max(b.resnet.workspace_size(H, W, threads))
                                                  .max(b.fpn.workspace_size(h, w, threads))
                                                  .bytes());
  if (!workspace) std::abort();
  const adapt3r::Span<std::byte> memory = workspace.value().memory();
  std::vector<std::uint8_t> rgb(static_cast<std::size_t>(H * W * 3));
  for (std::size_t i = 0; i < rgb.size(); ++i)
    rgb[i] = static_cast<std::uint8_t>((i * 2654435761u) >> 24);
  std::vector<float> x(static_cast<std::size_t>(3 * H * W)),
      l1(static_cast<std::size_t>(256 * h * w)), out(static_cast<std::size_t>(hidden * h * w));
  (void)adapt3r::backbone::clip_normalize<float>(adapt3r::Span<const std::uint8_t>(rgb), H, W,
                                                 adapt3r::Span<float>(x));
  const auto& norm = adapt3r::backbone::input_normalization(b.resnet.type());
  // The whole stage hands layer1 to the FPN as the encoder does (panels where they fit); either
  // stage alone takes or gives planes, what a caller of one module gets.
  const adapt3r::nn::FeatureLayout l1_layout = stage >= 2 && b.fpn.accepts_panels(h, w)
                                                   ? adapt3r::nn::FeatureLayout::panels
                                                   : adapt3r::nn::FeatureLayout::planes;
  for (auto _ : state) {
    if (stage == 2)
      (void)adapt3r::backbone::normalize_input<float>(adapt3r::Span<const std::uint8_t>(rgb), H, W,
                                                      adapt3r::Span<float>(x), norm);
    if (stage != 1) b.resnet.forward(x.data(), H, W, l1.data(), memory, &pool, l1_layout);
    if (stage != 0) b.fpn.forward(l1.data(), h, w, out.data(), memory, &pool, l1_layout);
    benchmark::DoNotOptimize(out.data());
    benchmark::DoNotOptimize(l1.data());
    benchmark::ClobberMemory();
  }
  double macs = 0;
  if (stage != 1) macs += b.resnet.macs(H, W);
  if (stage != 0) macs += b.fpn.macs(h, w);
  state.counters["GFLOP/s"] = benchmark::Counter(
      2 * macs, benchmark::Counter::kIsIterationInvariantRate, benchmark::Counter::kIs1000);
  state.counters["threads"] = threads;
}

}  // namespace

BENCHMARK(BM_backbone)
    ->ArgNames({"stage", "threads", "kind"})
    ->ArgsProduct({{0, 1, 2, 3}, {1, 2}, {0, 1, 2}})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
