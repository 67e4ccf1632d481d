// SPDX-License-Identifier: MIT
// The whole pipeline, RGB-D observation → action chunk (Policy::predict_chunk), with ACT (chunk
// 10), BAKU (chunk 15) and Diffusion Policy (chunk 8, down_dims 256/512/1024, 10 DDIM steps) at the
// paper's sizes, on 1 and 2 threads, on the bundled sample observation. Weights: the untrained
// demo models (model/demo_model.hpp, seed 1), written on first use to $ADAPT3R_DEMO_DIR (default:
// this binary's folder) so that bench/compare_policy.py can run PyTorch on the same files.
//
// Names: policy/<head>/threads:<t> (diffusion_policy_bf16: the same file, bfloat16 UNet weights);
// counter GFLOP = Policy::flops() per query.
#include <benchmark/benchmark.h>

#include <sys/stat.h>
#include <cstdlib>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "adapt3r/model/demo_model.hpp"
#include "adapt3r/observation/observation.hpp"
#include "adapt3r/policy/policy.hpp"

namespace {

using namespace adapt3r;
// Variant 3 is the Diffusion Policy file loaded with bfloat16 UNet weights (PolicyOptions::dp_weights).
const char* const kHeads[] = {"act", "baku", "diffusion_policy", "diffusion_policy"};
const char* const kNames[] = {"act", "baku", "diffusion_policy", "diffusion_policy_bf16"};

std::string demo_dir() {
  const char* d = std::getenv("ADAPT3R_DEMO_DIR");
  return d ? d : ADAPT3R_BENCH_BINARY_DIR;
}

const policy::Policy<float>& get_policy(int head) {
  static std::map<int, std::unique_ptr<policy::Policy<float>>> cache;
  auto& slot = cache[head];
  if (!slot) {
    const std::string name = kHeads[head];
    const std::string path = demo_dir() + "/demo_" + name + ".safetensors";
    struct stat st {};
    if (::stat(path.c_str(), &st) != 0) {
      auto r = model::write_demo_model(path, model::demo_config(name), 1,
                                       [](model::WeightStore& ws) -> VoidResult {
                                         ADAPT3R_RETURN_IF_ERROR(policy::Policy<float>::load(ws));
                                         return Ok{};
                                       });
      if (!r) std::abort();
    }
    policy::PolicyOptions options;
    if (head == 3) options.head.weights = heads::WeightPrecision::bfloat16;
    auto p = policy::Policy<float>::load(path, options);
    if (!p) std::abort();
    slot = std::make_unique<policy::Policy<float>>(std::move(p).value());
  }
  return *slot;
}

const LoadedObservation& sample() {
  static const LoadedObservation obs = [] {
    auto o = load_observation(ADAPT3R_BENCH_SOURCE_DIR "/data/sample/observation.safetensors",
                              ObservationSpec::libero());
    if (!o) std::abort();
    return std::move(o).value();
  }();
  return obs;
}

void BM_policy(benchmark::State& state) {
  const auto& p = get_policy(static_cast<int>(state.range(0)));
  auto w = p.make_workspace(static_cast<int>(state.range(1)));
  if (!w) std::abort();
  std::vector<float> chunk(static_cast<std::size_t>(p.chunk_size() * p.action_dim()));
  if (p.predict_chunk(sample().view, w.value(), Span<float>(chunk.data(), chunk.size())) !=
      Status::ok)
    std::abort();
  for (auto _ : state) {
    const Status s =
        p.predict_chunk(sample().view, w.value(), Span<float>(chunk.data(), chunk.size()));
    benchmark::DoNotOptimize(s);
  }
  state.counters["GFLOP"] = p.flops() * 1e-9;
  state.counters["Hz"] = benchmark::Counter(1.0, benchmark::Counter::kIsIterationInvariantRate);
}

void register_all() {
  for (int h = 0; h < 4; ++h)
    for (int t : {1, 2})
      benchmark::RegisterBenchmark(
          (std::string("policy/") + kNames[h] + "/threads:" + std::to_string(t)).c_str(), BM_policy)
          ->Args({h, t})
          ->Unit(benchmark::kMillisecond)
          ->UseRealTime()
          ->MinTime(h >= 2 ? 2.0 : 0.5);
}
const int registered = (register_all(), 0);

}  // namespace
