// SPDX-License-Identifier: MIT
// FPS benchmarks: adapt3r's sampler vs the plain scalar loop (naive_fps.hpp), issue workloads.
//
// GFLOP/s counts 3 flops (sub, mul, add) per point, sample and dimension: real arithmetic for
// brute force and the loop, brute-force-equivalent for the pruned path.
#include <benchmark/benchmark.h>

#include <cstdint>
#include <random>
#include <vector>

#include "adapt3r/compute/thread_pool.hpp"
#include "adapt3r/sampling/farthest_point_sampler.hpp"
#include "naive_fps.hpp"

namespace {

using adapt3r::Span;
using namespace adapt3r::sampling;

// Row-major [n, stride] in [-1, 1), fixed seed; the reference's feat layout has stride 60.
template <class Scalar>
std::vector<Scalar> cloud(std::ptrdiff_t n, std::ptrdiff_t stride, std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<Scalar> v(static_cast<std::size_t>(n * stride));
  for (auto& x : v) x = static_cast<Scalar>(u(rng));
  return v;
}

void set_counters(benchmark::State& state, std::ptrdiff_t n, std::ptrdiff_t count,
                  std::ptrdiff_t dims) {
  const double flops =
      3.0 * static_cast<double>(n) * static_cast<double>(count) * static_cast<double>(dims);
  state.counters["GFLOP/s"] =
      benchmark::Counter(flops * 1e-9, benchmark::Counter::kIsIterationInvariantRate);
  state.counters["N"] = static_cast<double>(n);
  state.counters["count"] = static_cast<double>(count);
  state.counters["D"] = static_cast<double>(dims);
}

template <class Scalar>
void run_adapt3r(benchmark::State& state, std::ptrdiff_t n, std::ptrdiff_t count,
                 std::ptrdiff_t dims, std::ptrdiff_t stride, FpsPath path,
                 LookAhead look_ahead = LookAhead::automatic) {
  const std::vector<Scalar> pts = cloud<Scalar>(n, stride, 1234u);
  FarthestPointSampler<Scalar> fps(n, dims);
  std::vector<std::int64_t> idx(static_cast<std::size_t>(count));
  FpsOptions o;
  o.path = path;
  o.look_ahead = look_ahead;
  const PointsView<Scalar> view(pts.data(), n, dims, stride);
  std::ptrdiff_t passes = 0;
  for (auto _ : state) {
    const FpsResult r = fps.sample(view, count, Span<std::int64_t>(idx), o);
    passes = r.passes;
    benchmark::DoNotOptimize(r.distinct_found);
    benchmark::DoNotOptimize(idx.data());
    benchmark::ClobberMemory();
  }
  set_counters(state, n, count, dims);
  state.counters["passes"] = static_cast<double>(passes);
}

// One cloud split over a pool's threads (FarthestPointSampler::sample(..., pool)); the indices
// are checked against the one-thread call before timing. Timed in real time (UseRealTime).
// With look_ahead == never, one pass per sample (the look-ahead's effect, in the same run).
void run_adapt3r_pool(benchmark::State& state, std::ptrdiff_t n, std::ptrdiff_t count,
                      std::ptrdiff_t dims, std::ptrdiff_t stride, int threads,
                      LookAhead look_ahead = LookAhead::automatic) {
  const std::vector<float> pts = cloud<float>(n, stride, 1234u);
  FarthestPointSampler<float> fps(n, dims);
  adapt3r::ThreadPool pool(threads);
  std::vector<std::int64_t> idx(static_cast<std::size_t>(count)), one(idx.size());
  const PointsView<float> view(pts.data(), n, dims, stride);
  FpsOptions o, plain;
  o.look_ahead = look_ahead;
  plain.look_ahead = LookAhead::never;
  if (!fps.sample(view, count, Span<std::int64_t>(one), plain).ok() ||
      !fps.sample(view, count, Span<std::int64_t>(idx), o, {}, &pool).ok() || idx != one) {
    state.SkipWithError("the pooled sampler's indices differ from the one-thread ones");
    return;
  }
  int used = 1;
  std::ptrdiff_t passes = 0;
  for (auto _ : state) {
    const FpsResult r = fps.sample(view, count, Span<std::int64_t>(idx), o, {}, &pool);
    used = r.threads;
    passes = r.passes;
    benchmark::DoNotOptimize(idx.data());
    benchmark::ClobberMemory();
  }
  set_counters(state, n, count, dims);
  state.counters["threads_used"] = static_cast<double>(used);
  state.counters["passes"] = static_cast<double>(passes);
}

template <class Scalar>
void run_naive(benchmark::State& state, std::ptrdiff_t n, std::ptrdiff_t count, std::ptrdiff_t dims,
               std::ptrdiff_t stride) {
  const std::vector<Scalar> pts = cloud<Scalar>(n, stride, 1234u);
  std::vector<std::int64_t> idx(static_cast<std::size_t>(count));
  std::vector<Scalar> dist(static_cast<std::size_t>(n));
  for (auto _ : state) {
    fps_bench::naive_fps(pts.data(), n, dims, stride, count, 0, idx.data(), dist.data());
    benchmark::DoNotOptimize(idx.data());
    benchmark::ClobberMemory();
  }
  set_counters(state, n, count, dims);
}

// 2048 -> 512 at D = 30: the reference's feat mode, first 30 columns of a [2048, 60] matrix.
void BM_fps_2048_512_d30_adapt3r(benchmark::State& s) {
  run_adapt3r<float>(s, 2048, 512, 30, 60, FpsPath::automatic);
}
void BM_fps_2048_512_d30_naive(benchmark::State& s) { run_naive<float>(s, 2048, 512, 30, 60); }
void BM_fps_2048_512_d30_pool1(benchmark::State& s) { run_adapt3r_pool(s, 2048, 512, 30, 60, 1); }
void BM_fps_2048_512_d30_pool2(benchmark::State& s) { run_adapt3r_pool(s, 2048, 512, 30, 60, 2); }
void BM_fps_2048_512_d30_pool1_plain(benchmark::State& s) {
  run_adapt3r_pool(s, 2048, 512, 30, 60, 1, LookAhead::never);
}
void BM_fps_2048_512_d30_pool2_plain(benchmark::State& s) {
  run_adapt3r_pool(s, 2048, 512, 30, 60, 2, LookAhead::never);
}
void BM_fps_2048_512_d30_adapt3r_double(benchmark::State& s) {
  run_adapt3r<double>(s, 2048, 512, 30, 60, FpsPath::automatic);
}
void BM_fps_2048_512_d30_naive_double(benchmark::State& s) {
  run_naive<double>(s, 2048, 512, 30, 60);
}
// 2048 -> 512 at D = 3: pos mode.
void BM_fps_2048_512_d3_adapt3r(benchmark::State& s) {
  run_adapt3r<float>(s, 2048, 512, 3, 3, FpsPath::automatic);
}
void BM_fps_2048_512_d3_brute(benchmark::State& s) {
  run_adapt3r<float>(s, 2048, 512, 3, 3, FpsPath::brute_force);
}
void BM_fps_2048_512_d3_naive(benchmark::State& s) { run_naive<float>(s, 2048, 512, 3, 3); }
// 32768 -> 512 at D = 3: two full-resolution 128 x 128 cameras.
void BM_fps_32768_512_d3_adapt3r(benchmark::State& s) {
  run_adapt3r<float>(s, 32768, 512, 3, 3, FpsPath::automatic);
}
void BM_fps_32768_512_d3_brute(benchmark::State& s) {
  run_adapt3r<float>(s, 32768, 512, 3, 3, FpsPath::brute_force);
}
void BM_fps_32768_512_d3_naive(benchmark::State& s) { run_naive<float>(s, 32768, 512, 3, 3); }
// 131072 -> 4096 at D = 3.
void BM_fps_131072_4096_d3_adapt3r(benchmark::State& s) {
  run_adapt3r<float>(s, 131072, 4096, 3, 3, FpsPath::automatic);
}
void BM_fps_131072_4096_d3_brute(benchmark::State& s) {
  run_adapt3r<float>(s, 131072, 4096, 3, 3, FpsPath::brute_force);
}
void BM_fps_131072_4096_d3_naive(benchmark::State& s) { run_naive<float>(s, 131072, 4096, 3, 3); }

}  // namespace

BENCHMARK(BM_fps_2048_512_d30_adapt3r)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_fps_2048_512_d30_naive)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_fps_2048_512_d30_pool1)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_fps_2048_512_d30_pool2)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_fps_2048_512_d30_pool1_plain)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_fps_2048_512_d30_pool2_plain)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_fps_2048_512_d30_adapt3r_double)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_fps_2048_512_d30_naive_double)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_fps_2048_512_d3_adapt3r)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_fps_2048_512_d3_brute)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_fps_2048_512_d3_naive)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_fps_32768_512_d3_adapt3r)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_fps_32768_512_d3_brute)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_fps_32768_512_d3_naive)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_fps_131072_4096_d3_adapt3r)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_fps_131072_4096_d3_brute)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_fps_131072_4096_d3_naive)->Unit(benchmark::kMillisecond)->Iterations(2);
