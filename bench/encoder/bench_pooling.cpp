// SPDX-License-Identifier: MIT
// The Adapt3R attention pooling at the reference size (512 points × 180 channels, hidden 256,
// 4 heads, out 256) on 1 and 2 threads, float and double, plus the small per-step parts
// (lowdim MLPProj, task encoder, lang_proj). bench/compare_pooling.py runs this beside the same
// module in PyTorch and the GEMM peak of bench_gemm, in one command.
#include <benchmark/benchmark.h>

#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "adapt3r/compute/thread_pool.hpp"
#include "adapt3r/compute/workspace.hpp"
#include "adapt3r/encoder/attention_extractor.hpp"
#include "adapt3r/encoder/mlp_proj.hpp"
#include "adapt3r/io/safetensors.hpp"
#include "adapt3r/io/safetensors_writer.hpp"
#include "adapt3r/model/weight_store.hpp"

using namespace adapt3r;

namespace {
constexpr std::int64_t kIn = 180, kHidden = 256, kHeads = 4, kOut = 256, kPoints = 512;

/// FLOPs of one forward (2 per multiply-add): K/V MLPs, scores, weighted sum, final projection.
constexpr double pooling_flops() {
  return 2.0 * kPoints * (2.0 * kIn * kHidden + 6.0 * kHidden * kHidden) +
         2.0 * 2.0 * kHeads * kPoints * kHidden + 2.0 * kHeads * kHidden * kOut;
}

std::vector<float> random_values(std::size_t n, float scale, std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> d(0.f, scale);
  std::vector<float> v(n);
  for (auto& x : v) x = d(rng);
  return v;
}

// A model file in memory holding the reference-size extractor with random weights.
model::WeightStore reference_store(std::vector<std::byte>& bytes) {
  io::SafetensorsWriter w;
  std::uint32_t seed = 1;
  auto add = [&](const std::string& name, std::vector<std::uint64_t> shape) {
    std::uint64_t n = 1;
    for (auto d : shape) n *= d;
    const float scale = shape.size() == 2 ? 1.f / std::sqrt(static_cast<float>(shape[1])) : 0.1f;
    const auto v = random_values(static_cast<std::size_t>(n), scale, seed++);
    if (!w.add<float>("encoder.pointcloud_extractor." + name, shape,
                      Span<const float>(v.data(), v.size()))
             .ok())
      std::abort();
  };
  const auto h = static_cast<std::uint64_t>(kHidden);
  add("queries", {static_cast<std::uint64_t>(kHeads), h});
  for (const char* m : {"K_mlp.", "V_mlp."}) {
    add(std::string(m) + "0.weight", {h, static_cast<std::uint64_t>(kIn)});
    add(std::string(m) + "0.bias", {h});
    for (const char* i : {"3", "6", "9"}) {
      add(std::string(m) + i + ".weight", {h, h});
      add(std::string(m) + i + ".bias", {h});
    }
  }
  add("final_projection.weight",
      {static_cast<std::uint64_t>(kOut), static_cast<std::uint64_t>(kHeads) * h});
  add("final_projection.bias", {static_cast<std::uint64_t>(kOut)});
  if (!w.set_metadata("adapt3r.format_version", "1").ok() ||
      !w.set_metadata("adapt3r.config", "{}").ok())
    std::abort();
  bytes = w.serialize();
  auto st = io::Safetensors::parse(Span<const std::byte>(bytes.data(), bytes.size()));
  if (!st) std::abort();
  auto ws = model::WeightStore::from(std::move(st).value());
  if (!ws) std::abort();
  return std::move(ws).value();
}

template <class Scalar>
void BM_pooling_reference(benchmark::State& state) {
  const int threads = static_cast<int>(state.range(0));
  std::vector<std::byte> bytes;
  auto store = reference_store(bytes);
  encoder::AttentionExtractorConfig cfg;  // defaults are the reference size
  auto ex = encoder::AttentionExtractor<Scalar>::load(store, cfg);
  if (!ex) {
    state.SkipWithError(ex.error().what().c_str());
    return;
  }
  ThreadPool pool(threads);
  auto mem = Workspace::create(ex.value().workspace_size(kPoints, threads).bytes());
  const auto xf = random_values(static_cast<std::size_t>(kPoints * kIn), 1.f, 7);
  const std::vector<Scalar> x(xf.begin(), xf.end());
  auto mask = std::make_unique<bool[]>(kPoints);
  for (std::size_t i = 0; i < static_cast<std::size_t>(kPoints); ++i)
    mask[i] = i % 4 != 0;  // a quarter cropped
  std::vector<Scalar> y(kOut);
  for (auto _ : state) {
    const Status s =
        ex.value().forward(x.data(), kPoints, mask.get(), y.data(), mem.value().memory(), &pool);
    benchmark::DoNotOptimize(s);
    benchmark::DoNotOptimize(y.data());
    benchmark::ClobberMemory();
  }
  state.counters["GFLOP/s"] =
      benchmark::Counter(pooling_flops() * 1e-9, benchmark::Counter::kIsIterationInvariantRate);
  state.counters["threads"] = threads;
}

// The proprioception encoder as the heads use it (5 -> 256, one Linear, one row).
void BM_lowdim_mlpproj(benchmark::State& state) {
  io::SafetensorsWriter w;
  const auto wv = random_values(256 * 5, 0.4f, 3), bv = random_values(256, 0.1f, 4);
  if (!w.add<float>("p.0.weight", {256, 5}, Span<const float>(wv.data(), wv.size())).ok() ||
      !w.add<float>("p.0.bias", {256}, Span<const float>(bv.data(), bv.size())).ok() ||
      !w.set_metadata("adapt3r.format_version", "1").ok() ||
      !w.set_metadata("adapt3r.config", "{}").ok())
    std::abort();
  auto bytes = w.serialize();
  auto ws = model::WeightStore::from(
      io::Safetensors::parse(Span<const std::byte>(bytes.data(), bytes.size())).value());
  encoder::MLPProjConfig cfg;
  auto mlp = encoder::MLPProj<float>::load(ws.value(), cfg, "p.");
  if (!mlp) std::abort();
  auto mem = Workspace::create(mlp.value().workspace_size(1).bytes());
  std::vector<float> x(5, 0.3f), y(256);
  for (auto _ : state) {
    const Status s = mlp.value().forward(x.data(), 1, y.data(), mem.value().memory());
    benchmark::DoNotOptimize(s);
    benchmark::DoNotOptimize(y.data());
  }
}
}  // namespace

BENCHMARK_TEMPLATE(BM_pooling_reference, float)
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kMicrosecond)
    ->UseRealTime();
BENCHMARK_TEMPLATE(BM_pooling_reference, double)
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kMicrosecond)
    ->UseRealTime();
BENCHMARK(BM_lowdim_mlpproj)->Unit(benchmark::kNanosecond);
