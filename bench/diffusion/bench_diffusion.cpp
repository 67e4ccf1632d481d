// SPDX-License-Identifier: MIT
// Diffusion Policy head at paper size (down_dims 256/512/1024, cond 512, step embedding 256,
// chunk 8): one UNet pass, its convolutions alone and the 10-step DDIM loop, float32 and
// bf16/fp16 weights, 1 and 2 threads; and the machine's memory read bandwidth (summing a 1 GiB
// float array), since the loop streams ~1.6 GB of float32 weights per forward. Weights: the lattice of
// tools/fixtures/diffusion.py::lattice_tensor (names/shapes from tests/data/diffusion/
// dp_paper_pass.safetensors), the same values bench/compare_diffusion.py gives PyTorch.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <memory>
#include <string>
#include <vector>

#include "adapt3r/compute/thread_pool.hpp"
#include "adapt3r/compute/workspace.hpp"
#include "adapt3r/heads/diffusion_policy.hpp"
#include "adapt3r/io/json.hpp"
#include "adapt3r/io/safetensors.hpp"
#include "adapt3r/io/safetensors_writer.hpp"
#include "adapt3r/model/weight_store.hpp"
#include "support/dp_lattice.hpp"

namespace {

using namespace adapt3r;
using Head = heads::DiffusionPolicyHead<float>;

using adapt3r::test::lattice_tensor;

// [0] full, [1] bf16, [2] fp16.
const Head& head(int precision) {
  static std::unique_ptr<Head> heads_[3];
  if (!heads_[precision]) {
    std::string head_json;
    auto file = adapt3r::test::paper_dp_model_bytes(
        ADAPT3R_BENCH_DATA_DIR "/diffusion/dp_paper_pass.safetensors", head_json);
    if (!file) std::abort();
    const std::vector<std::byte> bytes = std::move(file).value();
    auto st = io::Safetensors::parse(Span<const std::byte>(bytes.data(), bytes.size()));
    if (!st) std::abort();
    auto ws = model::WeightStore::from(std::move(st).value());
    if (!ws) std::abort();
    auto cfg = ws.value().config().object("head");
    if (!cfg) std::abort();
    Head::LoadOptions o;
    o.weights = precision == 0   ? heads::WeightPrecision::full
                : precision == 1 ? heads::WeightPrecision::bfloat16
                                 : heads::WeightPrecision::float16;
    auto h = Head::load(ws.value(), cfg.value(), o);
    if (!h) std::abort();
    heads_[precision] = std::make_unique<Head>(std::move(h).value());
  }
  return *heads_[precision];
}

// Inputs shared with bench/compare_diffusion.py: lattice_tensor("input.<name>") (noise scaled by 4).
struct Inputs {
  std::vector<float> perc = lattice_tensor("input.z_perc", {256}),
                     low = lattice_tensor("input.z_low", {128}),
                     task = lattice_tensor("input.task", {256}),
                     cond = lattice_tensor("input.cond", {512}),
                     noise = lattice_tensor("input.noise", {8, 7});
  Inputs() {
    for (auto& v : noise) v *= 4;
    for (auto& v : cond) v *= 4;
  }
};

void counters(benchmark::State& state, const Head& h, double flops, double bytes, int threads) {
  state.counters["GFLOP/s"] = benchmark::Counter(
      flops, benchmark::Counter::kIsIterationInvariantRate, benchmark::Counter::kIs1000);
  state.counters["weight_GB/s"] = benchmark::Counter(
      bytes, benchmark::Counter::kIsIterationInvariantRate, benchmark::Counter::kIs1000);
  state.counters["Hz"] = benchmark::Counter(1, benchmark::Counter::kIsIterationInvariantRate);
  state.counters["threads"] = threads;
  state.counters["weight_MB"] = static_cast<double>(h.weight_bytes()) / 1e6;
}

void BM_unet_pass(benchmark::State& state) {
  const int precision = static_cast<int>(state.range(0)),
            threads = static_cast<int>(state.range(1));
  const Head& h = head(precision);
  ThreadPool pool(threads);
  auto ws = Workspace::create(h.unet_workspace_size(threads).bytes());
  if (!ws) std::abort();
  const Inputs in;
  std::vector<float> eps(in.noise.size());
  for (auto _ : state) {
    if (h.unet_forward(in.noise.data(), 90, in.cond.data(), eps.data(), ws.value().memory(),
                       &pool) != Status::ok)
      state.SkipWithError("unet_forward failed");
    benchmark::DoNotOptimize(eps.data());
    benchmark::ClobberMemory();
  }
  const double bytes =
      static_cast<double>(h.unet().conv_weight_bytes() + h.unet().film_weight_bytes());
  counters(state, h, h.flops_per_step(), bytes, threads);
}

// One pass's convolutions alone, in the pass's order and shapes (im2col, weight-streaming GEMM,
// bias; no GroupNorm, Mish, FiLM or skips): what the loop's step would take if the rest were free.
void BM_unet_convs(benchmark::State& state) {
  const int precision = static_cast<int>(state.range(0)),
            threads = static_cast<int>(state.range(1));
  const auto& unet = head(precision).unet();
  ThreadPool pool(threads);
  std::size_t x_elems = 0, y_elems = 0, scratch_elems = 0;
  double macs = 0;
  unet.for_each_convolution([&](const auto& conv, std::ptrdiff_t T) {
    x_elems = std::max(x_elems, static_cast<std::size_t>(conv.in_channels() * T));
    y_elems = std::max(y_elems, static_cast<std::size_t>(conv.out_channels() * conv.out_length(T)));
    scratch_elems = std::max(scratch_elems, conv.scratch_count(T, threads));
    macs += conv.macs(T);
  });
  // Every buffer from one workspace, 64-byte aligned as the pass's own are.
  const auto lay_out = [&](BufferLayout& layout) {
    struct {
      Span<float> x, y, scratch;
    } b{layout.take<float>(x_elems), layout.take<float>(y_elems),
        layout.take<float>(scratch_elems)};
    return b;
  };
  BufferLayout measure;
  lay_out(measure);
  auto ws = Workspace::create(measure.size_bytes());
  if (!ws) std::abort();
  BufferLayout carve(ws.value().memory());
  const auto b = lay_out(carve);
  for (float& v : b.x) v = 0.25f;
  for (auto _ : state) {
    unet.for_each_convolution([&](const auto& conv, std::ptrdiff_t T) {
      conv.forward(b.x.data(), T, b.y.data(), b.scratch, &pool);
    });
    benchmark::DoNotOptimize(b.y.data());
    benchmark::ClobberMemory();
  }
  const double bytes = static_cast<double>(unet.conv_weight_bytes());
  counters(state, head(precision), 2 * macs, bytes, threads);
  state.counters["weight_MB"] = bytes / 1e6;
}

void BM_dp_forward(benchmark::State& state) {
  const int precision = static_cast<int>(state.range(0)),
            threads = static_cast<int>(state.range(1));
  const Head& h = head(precision);
  ThreadPool pool(threads);
  auto ws = Workspace::create(h.workspace_size(threads).bytes());
  if (!ws) std::abort();
  const Inputs in;
  std::vector<float> actions(in.noise.size());
  const heads::HeadInputs<float> x{in.perc.data(), in.low.data(), in.task.data(),
                                   Span<const float>(in.noise.data(), in.noise.size())};
  for (auto _ : state) {
    if (h.forward(x, actions.data(), ws.value().memory(), &pool) != Status::ok)
      state.SkipWithError("forward failed");
    benchmark::DoNotOptimize(actions.data());
    benchmark::ClobberMemory();
  }
  counters(state, h, 10 * h.flops_per_step(), static_cast<double>(h.streamed_bytes_per_forward()),
           threads);
}

}  // namespace

// precision: 0 = float32, 1 = bf16, 2 = fp16 weights; each on 1 and 2 threads.
void precisions_and_threads(benchmark::internal::Benchmark* b) {
  b->ArgNames({"precision", "threads"});
  for (int threads : {1, 2})
    for (int precision : {0, 1, 2}) b->Args({precision, threads});
  b->Unit(benchmark::kMillisecond)->UseRealTime();
}
BENCHMARK(BM_unet_pass)->Apply(precisions_and_threads);
BENCHMARK(BM_unet_convs)->Apply(precisions_and_threads);
BENCHMARK(BM_dp_forward)->Apply(precisions_and_threads);
