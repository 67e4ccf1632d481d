// SPDX-License-Identifier: MIT
// The hardware limits the compare_*.py scripts measure against, in the same run (bench/limits.py
// runs this binary and keeps the best repetition):
//
//   BM_fma_peak/threads:T        float32 arithmetic peak: every participant runs a register-resident
//                                loop of independent multiply-adds; GFLOP/s counts 2 per FMA.
//   BM_read_bandwidth/threads:T  memory read bandwidth: a sum over a 1 GiB float array (far larger
//                                than the caches; 64-byte aligned, allocated and written once,
//                                before any timing), split in contiguous halves between the
//                                participants, each read as 4 streams side by side; GB/s.
//   BM_read_cached/bytes:B/threads:T
//                                read bandwidth with a B-byte working set: the same sum over a B-byte
//                                float array (aligned and written once likewise), split between the
//                                participants in contiguous cache-line-aligned parts, each always
//                                read by the same participant (ThreadPool's static partition); one
//                                untimed pass first, so a set that fits stays warm in the caches
//                                (private L1/L2 hold their part, L3 is shared); one iteration
//                                repeats the pass until it has read at least 256 MiB, so that
//                                dispatching the threads costs little against the reads; GB/s.
//                                B: the byte counts in the environment variable ADAPT3R_READ_BYTES
//                                (comma-separated, e.g. ADAPT3R_READ_BYTES=524288,101225000), or
//                                by default 512 KiB, 16 MiB and 128 MiB; bench/limits.py passes
//                                the sizes it needs and selects the benchmarks by name
//                                (--benchmark_filter), so the probes it does not ask for cost
//                                nothing.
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

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <memory>
#include <string>
#include <utility>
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

// A float array of n elements, 64-byte aligned, written once (every page touched) on creation.
// Aligned so that every vector load of sum_floats stays within one cache line: a 64-byte load
// straddling two lines (new float[] is only 16-byte aligned) costs up to 40 % of the DRAM read
// bandwidth here (AVX-512, a sum over 1 GiB: 31 against 43 GB/s on one thread, 49 against 85 on two).
class AlignedBuffer {
 public:
  static constexpr std::size_t kLineFloats = 64 / sizeof(float);

  explicit AlignedBuffer(std::size_t n) : raw_(new float[n + kLineFloats]), n_(n) {
    const auto addr = reinterpret_cast<std::uintptr_t>(raw_.get());
    data_ = raw_.get() + (kLineFloats - (addr / sizeof(float)) % kLineFloats) % kLineFloats;
    for (std::size_t i = 0; i < n_; ++i) data_[i] = static_cast<float>(i & 255) * 0.5f;
  }
  [[nodiscard]] const float* data() const noexcept { return data_; }
  [[nodiscard]] std::size_t size() const noexcept { return n_; }

 private:
  std::unique_ptr<float[]> raw_;
  float* data_ = nullptr;
  std::size_t n_ = 0;
};

constexpr std::size_t kReadFloats = (std::size_t(1) << 30) / sizeof(float);

// The 1 GiB array, allocated on first use.
const float* read_buffer() {
  static const AlignedBuffer data(kReadFloats);
  return data.data();
}

// Sum of x[0, n): the range is cut into kStreams contiguous pieces of a multiple of kWidth floats
// read side by side, each into kWidth independent partial sums (vectorised: with AVX-512, 8 vaddps
// with a zmm memory operand into 8 independent accumulators per step, which covers add latency x
// add ports, so even an L1-resident read is load bound, not add bound). Several streams per core
// keep more DRAM requests in flight than one (about 15 % more bandwidth on one core here).
float sum_floats(const float* x, std::size_t n) noexcept {
  constexpr std::size_t kStreams = 4;
  // 128-bit vectors (NEON, SSE2): 4 registers per stream, so that the 16 accumulators stay in
  // registers; wider ones: 32 floats (2 zmm / 4 ymm per stream).
  constexpr std::size_t kWidth = kLanes == 4 ? 16 : 32;
  float acc[kStreams][kWidth] = {};
  const std::size_t piece = n / kStreams / kWidth * kWidth;  // aligned pieces for aligned x
  std::size_t i = 0;
  for (; i + kWidth <= piece; i += kWidth) {
    for (std::size_t s = 0; s < kStreams; ++s) {
      for (std::size_t k = 0; k < kWidth; ++k) acc[s][k] += x[s * piece + i + k];
    }
  }
  // i == piece. The partial sums: the streams lane by lane into `red`, then its lanes pairwise
  // (vectorised; a chain of kStreams x kWidth dependent scalar adds would take as long as reading
  // several KiB from L1, which a small working set's many short calls would notice). A separate
  // array: reducing in `acc` itself makes GCC for AArch64 store the accumulators in the loop.
  static_assert(kStreams == 4, "the reduction below adds 4 streams");
  float red[kWidth];
  for (std::size_t k = 0; k < kWidth; ++k) {
    red[k] = (acc[0][k] + acc[1][k]) + (acc[2][k] + acc[3][k]);
  }
  for (std::size_t w = kWidth / 2; w > 0; w /= 2) {
    for (std::size_t k = 0; k < w; ++k) red[k] += red[k + w];
  }
  float total = red[0];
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

// The BM_read_cached arrays, one per working-set size, allocated on first use.
const AlignedBuffer& cached_buffer(std::size_t floats) {
  static std::map<std::size_t, std::unique_ptr<AlignedBuffer>> buffers;
  auto& b = buffers[floats];
  if (!b) b = std::make_unique<AlignedBuffer>(floats);
  return *b;
}

constexpr std::size_t kCachedMinBytesPerIteration = std::size_t(256) << 20;

void BM_read_cached(benchmark::State& state) {
  const auto bytes = static_cast<std::size_t>(state.range(0));
  const int threads = static_cast<int>(state.range(1));
  const AlignedBuffer& buf = cached_buffer(bytes / sizeof(float));
  const std::size_t n = buf.size();
  constexpr std::size_t line = AlignedBuffer::kLineFloats;
  adapt3r::ThreadPool pool(threads);
  const auto parts = static_cast<std::size_t>(pool.threads());
  const std::size_t lines = n / line;
  // Participant p's part [first, second) of the floats: whole cache lines, the last part also
  // takes the tail.
  auto part = [&](std::size_t p) {
    const auto [b, e] = adapt3r::ThreadPool::partition(lines, parts, p);
    return std::pair<std::size_t, std::size_t>(b * line, p + 1 == parts ? n : e * line);
  };
  const std::size_t set_bytes = n * sizeof(float);
  const std::size_t passes =
      set_bytes == 0 ? 1 : (kCachedMinBytesPerIteration + set_bytes - 1) / set_bytes;
  std::vector<float> partial(parts);
  const float* data = buf.data();
  // n_passes sums of each participant's part. The compiler barrier between passes makes every pass
  // read the array again: without it, the sum of unchanged memory could be computed once.
  auto run = [&](std::size_t n_passes) {
    pool.parallel_for(parts, [&](std::size_t begin, std::size_t end) {
      for (std::size_t p = begin; p < end; ++p) {
        const auto [b, e] = part(p);
        float total = 0.0f;
        for (std::size_t r = 0; r < n_passes; ++r) {
          const float* x = data;
          benchmark::DoNotOptimize(x);
          total += sum_floats(x + b, e - b);
          benchmark::ClobberMemory();
        }
        partial[p] = total;
      }
    });
    benchmark::DoNotOptimize(partial.data());
    benchmark::ClobberMemory();
  };
  run(1);  // warm: the working set is now wherever it fits
  for (auto _ : state) run(passes);
  const double gb = static_cast<double>(set_bytes * passes) * 1e-9;
  state.counters["GB"] = gb;
  state.counters["GB/s"] = benchmark::Counter(gb, benchmark::Counter::kIsIterationInvariantRate);
  state.counters["threads"] = pool.threads();
  state.counters["bytes"] = static_cast<double>(set_bytes);
  state.counters["passes"] = static_cast<double>(passes);
}

// BM_read_cached/bytes:B/threads:{1,2} for every B of ADAPT3R_READ_BYTES (or the defaults).
// Registered before main() runs, like the BENCHMARK macros (after them: the limits print first).
int register_read_cached() {
  std::vector<std::int64_t> sizes;
  const char* env = std::getenv("ADAPT3R_READ_BYTES");
  if (env == nullptr || *env == '\0') {
    sizes = {std::int64_t(512) << 10, std::int64_t(16) << 20, std::int64_t(128) << 20};
  } else {
    const std::string list(env);
    std::size_t at = 0;
    while (at <= list.size()) {
      const std::size_t comma = std::min(list.find(',', at), list.size());
      const std::string item = list.substr(at, comma - at);
      char* end = nullptr;
      const long long v = std::strtoll(item.c_str(), &end, 10);
      if (item.empty() || end != item.c_str() + item.size() || v < 64) {
        std::fprintf(stderr,
                     "bench_limits: ADAPT3R_READ_BYTES=%s: expected comma-separated byte counts "
                     "of at least 64\n",
                     env);
        std::exit(2);
      }
      sizes.push_back(static_cast<std::int64_t>(v));
      at = comma + 1;
    }
  }
  auto* b = benchmark::RegisterBenchmark("BM_read_cached", BM_read_cached);
  b->ArgNames({"bytes", "threads"});
  for (const std::int64_t bytes : sizes) b->Args({bytes, 1})->Args({bytes, 2});
  b->Unit(benchmark::kMillisecond)->UseRealTime();
  return 0;
}

// Both limits on 1 and 2 threads, wall time.
void on_1_and_2_threads(benchmark::internal::Benchmark* b) {
  b->ArgNames({"threads"})->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();
}

}  // namespace

BENCHMARK(BM_fma_peak)->Apply(on_1_and_2_threads);
BENCHMARK(BM_read_bandwidth)->Apply(on_1_and_2_threads);

namespace {
[[maybe_unused]] const int read_cached_registered = register_read_cached();
}  // namespace
