// SPDX-License-Identifier: MIT
// The ACT head at chunk 10 and the BAKU head at chunk 15 (paper sizes, embed 256), batch 1, on 1
// and 2 threads. Weights and inputs: the parity fixtures' (tests/data/heads, hash recipe);
// bench/compare_heads.py times PyTorch on the same weights and inputs in the same run.
#include <benchmark/benchmark.h>

#include <cstdlib>
#include <string>
#include <vector>

#include "adapt3r/compute/thread_pool.hpp"
#include "adapt3r/compute/workspace.hpp"
#include "adapt3r/heads/act.hpp"
#include "adapt3r/heads/baku.hpp"
#include "adapt3r/io/safetensors.hpp"
#include "heads/heads_recipe.hpp"

namespace {

template <class Head>
struct Loaded {
  Head head;
  std::vector<float> z_perc, z_low, lang;
};

template <class Head>
const Loaded<Head>& loaded(const char* name) {
  static const Loaded<Head> l = [name] {
    auto st = adapt3r::io::Safetensors::open(std::string(ADAPT3R_BENCH_DATA_DIR "/heads/") + name);
    if (!st) std::abort();
    auto ws = heads_test::recipe_store(st.value());
    if (!ws) std::abort();
    auto cfg = ws.value().config().object("head");
    if (!cfg) std::abort();
    auto h = Head::load(ws.value(), cfg.value());
    if (!h) std::abort();
    auto get = [&](const char* t) {
      auto v = adapt3r::io::read_vector<float>(*st.value().find(t));
      if (!v) std::abort();
      return std::move(v).value();
    };
    return Loaded<Head>{std::move(h).value(), get("z_perc"), get("z_low"), get("lang")};
  }();
  return l;
}

template <class Head>
void run(benchmark::State& state, const char* fixture) {
  const int threads = static_cast<int>(state.range(0));
  const Loaded<Head>& l = loaded<Head>(fixture);
  adapt3r::ThreadPool pool(threads);
  auto workspace = adapt3r::Workspace::create(l.head.workspace_size(threads).bytes());
  if (!workspace) std::abort();
  std::vector<float> actions(static_cast<std::size_t>(l.head.chunk_size() * l.head.action_dim()));
  const adapt3r::heads::HeadInputs<float> in{l.z_perc.data(), l.z_low.data(), l.lang.data()};
  for (auto _ : state) {
    if (l.head.forward(in, actions.data(), workspace.value().memory(),
                       threads > 1 ? &pool : nullptr) != adapt3r::Status::ok)
      state.SkipWithError("forward failed");
    benchmark::DoNotOptimize(actions.data());
    benchmark::ClobberMemory();
  }
  state.counters["GFLOP/s"] = benchmark::Counter(
      l.head.flops(), benchmark::Counter::kIsIterationInvariantRate, benchmark::Counter::kIs1000);
  state.counters["MFLOP"] = l.head.flops() / 1e6;
  state.counters["threads"] = threads;
}

void BM_act_c10(benchmark::State& state) {
  run<adapt3r::heads::ActHead<float>>(state, "act_c10.safetensors");
}
void BM_baku_c15(benchmark::State& state) {
  run<adapt3r::heads::BakuHead<float>>(state, "baku_c15.safetensors");
}

}  // namespace

BENCHMARK(BM_act_c10)
    ->ArgName("threads")
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kMicrosecond)
    ->UseRealTime();
BENCHMARK(BM_baku_c15)
    ->ArgName("threads")
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kMicrosecond)
    ->UseRealTime();
