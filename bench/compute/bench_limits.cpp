// SPDX-License-Identifier: MIT
// The hardware limits the compare_*.py scripts measure against, in the same run (bench/limits.py
// runs this binary and keeps the best repetition):
//
//   BM_fma_peak/threads:T        float32 arithmetic peak: every participant runs a register-resident
//                                loop of independent multiply-adds; GFLOP/s counts 2 per FMA.
//   BM_read_bandwidth/threads:T  memory read bandwidth: a sum over a 1 GiB float array (far larger
//                                than the caches; allocated and written once, before any timing),
//                                split in contiguous halves between the participants, each read as
//                                4 streams side by side; GB/s.
//
// Threads: adapt3r::ThreadPool (the caller plus T - 1 workers), so 2 threads use both cores.
//
// The FMA kernel is portable C++17 without intrinsics: kVectors x kLanes independent accumulators
// updated as acc = acc * m + a. At -O3 GCC and Clang vectorise the kLanes dimension to one SIMD
// register and keep the kVectors registers live across the loop, so each step is kVectors FMA
// instructions with no load or store (with -march=native on an AVX-512 host: 16 vfmadd...ps on
// zmm registers; `objdump -d bench_limits | grep vfmadd` shows them). The independent chains must
// cover FMA latency x FMA ports (4 x 2 on current x86 cores), so the count is sized per ISA below
// with headroom. Without FMA hardware (no -march: x86-64 baseline SSE2) the same source compiles to
// separate multiplies and adds and the figure is that build's peak, lower; it is not the machine's.
// m < 1 keeps every accumulator converging to a / (1 - m) = 1: no overflow, no denormals.
#include <benchmark/benchmark.h>

#include <cstddef>
#include <cstdint>
#include <memory>
#include <vector>

#include "adapt3r/compute/thread_pool.hpp"

namespace {

#if defined(__AVX512F__)
constexpr int kLanes = 16;    // one zmm register of float32
constexpr int kVectors = 16;  // of 32 vector registers
#elif defined(__AVX__)
constexpr int kLanes = 8;     // one ymm register
constexpr int kVectors = 12;  // of 16 vector registers
#else
constexpr int kLanes = 4;     // one xmm / NEON register
constexpr int kVectors = 12;  // of 16 (SSE2) or 32 (NEON) vector registers
#endif
constexpr std::int64_t kSteps = std::int64_t(1) << 21;  // per participant and iteration (a few ms)

// kSteps rounds of acc = acc * m + a over the kVectors x kLanes accumulators; returns their sum so
// that the loop is observable.
float fma_chains(float m, float a) noexcept {
  float acc[kVectors][kLanes];
  for (int k = 0; k < kVectors; ++k) {
    for (int j = 0; j < kLanes; ++j) acc[k][j] = 1.0f + 0.125f * static_cast<float>(k);
  }
  for (std::int64_t s = 0; s < kSteps; ++s) {
    for (int k = 0; k < kVectors; ++k) {
      for (int j = 0; j < kLanes; ++j) acc[k][j] = acc[k][j] * m + a;
    }
  }
  float sum = 0.0f;
  for (int k = 0; k < kVectors; ++k) {
    for (int j = 0; j < kLanes; ++j) sum += acc[k][j];
  }
  return sum;
}

void BM_fma_peak(benchmark::State& state) {
  const int threads = static_cast<int>(state.range(0));
  adapt3r::ThreadPool pool(threads);
  std::vector<float> partial(static_cast<std::size_t>(threads));
  float m = 0.999f;
  float a = 0.001f;
  benchmark::DoNotOptimize(m);
  benchmark::DoNotOptimize(a);
  for (auto _ : state) {
    pool.parallel_for(static_cast<std::size_t>(threads), [&](std::size_t begin, std::size_t end) {
      for (std::size_t p = begin; p < end; ++p) partial[p] = fma_chains(m, a);
    });
    benchmark::DoNotOptimize(partial.data());
    benchmark::ClobberMemory();
  }
  const double gflop =
      2.0 * kVectors * kLanes * static_cast<double>(kSteps) * pool.threads() * 1e-9;
  state.counters["GFLOP"] = gflop;
  state.counters["GFLOP/s"] =
      benchmark::Counter(gflop, benchmark::Counter::kIsIterationInvariantRate);
  state.counters["threads"] = pool.threads();
  state.counters["lanes"] = kLanes;
  state.counters["vectors"] = kVectors;
}

constexpr std::size_t kReadFloats = (std::size_t(1) << 30) / sizeof(float);

// The array, allocated and written once (every page touched) on first use.
const float* read_buffer() {
  static const std::unique_ptr<float[]> data = [] {
    std::unique_ptr<float[]> d(new float[kReadFloats]);
    for (std::size_t i = 0; i < kReadFloats; ++i) d[i] = static_cast<float>(i & 255) * 0.5f;
    return d;
  }();
  return data.get();
}

// Sum of x[0, n): the range is cut into kStreams contiguous pieces read side by side, each into
// kWidth independent partial sums (vectorised; far from compute bound). Several streams per core
// keep more DRAM requests in flight than one (about 15 % more bandwidth on one core here).
float sum_floats(const float* x, std::size_t n) noexcept {
  constexpr std::size_t kStreams = 4;
  constexpr std::size_t kWidth = 32;
  float acc[kStreams][kWidth] = {};
  const std::size_t piece = n / kStreams;
  std::size_t i = 0;
  for (; i + kWidth <= piece; i += kWidth) {
    for (std::size_t s = 0; s < kStreams; ++s) {
      for (std::size_t k = 0; k < kWidth; ++k) acc[s][k] += x[s * piece + i + k];
    }
  }
  float total = 0.0f;
  for (std::size_t s = 0; s < kStreams; ++s) {
    for (std::size_t j = s * piece + i; j < (s + 1) * piece; ++j) total += x[j];
    for (float v : acc[s]) total += v;
  }
  for (std::size_t j = kStreams * piece; j < n; ++j) total += x[j];
  return total;
}

void BM_read_bandwidth(benchmark::State& state) {
  const int threads = static_cast<int>(state.range(0));
  const float* data = read_buffer();
  adapt3r::ThreadPool pool(threads);
  const auto parts = static_cast<std::size_t>(pool.threads());
  std::vector<float> partial(parts);
  for (auto _ : state) {
    pool.parallel_for(parts, [&](std::size_t begin, std::size_t end) {
      for (std::size_t p = begin; p < end; ++p) {
        const auto [b, e] = adapt3r::ThreadPool::partition(kReadFloats, parts, p);
        partial[p] = sum_floats(data + b, e - b);
      }
    });
    benchmark::DoNotOptimize(partial.data());
    benchmark::ClobberMemory();
  }
  const double gb = static_cast<double>(kReadFloats * sizeof(float)) * 1e-9;
  state.counters["GB"] = gb;
  state.counters["GB/s"] = benchmark::Counter(gb, benchmark::Counter::kIsIterationInvariantRate);
  state.counters["threads"] = pool.threads();
}

// Both limits on 1 and 2 threads, wall time.
void on_1_and_2_threads(benchmark::internal::Benchmark* b) {
  b->ArgNames({"threads"})->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();
}

}  // namespace

BENCHMARK(BM_fma_peak)->Apply(on_1_and_2_threads);
BENCHMARK(BM_read_bandwidth)->Apply(on_1_and_2_threads);
