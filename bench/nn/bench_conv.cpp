// SPDX-License-Identifier: MIT
// The backbone's convolutions (CLIP RN50 stem + layer1 + FPN on a 128×128 image, batch 1,
// encoder.md §3.2-3.3) through nn::Conv2d (implicit im2col + packed GEMM), next to an explicit
// im2col buffer + the same GEMM, on 1 and 2 threads. bench/compare_compute.py runs PyTorch's
// oneDNN convolutions on the same shapes (read from this binary's counters) in the same run.
// BM_conv1d: DP's UNet Conv1d / ConvTranspose1d at its short sequence lengths (ours only).
#include <benchmark/benchmark.h>

#include <random>
#include <vector>

#include "adapt3r/nn/conv.hpp"

namespace {

struct ConvShape {
  const char* name;
  int cin, cout, k, stride, pad, hw;  // square kernel, square H = W = hw input
};

// encoder.md §3.2 (stem, layer1) and §3.3 (FPN) at the 128×128 input.
const ConvShape kShapes[] = {
    {"stem.conv1", 3, 32, 3, 2, 1, 128},      {"stem.conv2", 32, 32, 3, 1, 1, 64},
    {"stem.conv3", 32, 64, 3, 1, 1, 64},      {"layer1.0.conv1", 64, 64, 1, 1, 0, 32},
    {"layer1.conv2", 64, 64, 3, 1, 1, 32},    {"layer1.conv3", 64, 256, 1, 1, 0, 32},
    {"layer1.1.conv1", 256, 64, 1, 1, 0, 32}, {"fpn.inner", 256, 60, 1, 1, 0, 32},
    {"fpn.layer", 60, 60, 3, 1, 1, 32},
};

std::vector<float> random_vector(std::size_t n) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(-1.f, 1.f);
  std::vector<float> v(n);
  for (auto& x : v) x = u(rng);
  return v;
}

adapt3r::nn::Conv2dOptions options(const ConvShape& s) {
  adapt3r::nn::Conv2dOptions o;
  o.in_channels = s.cin;
  o.out_channels = s.cout;
  o.kernel_h = o.kernel_w = s.k;
  o.stride_h = o.stride_w = s.stride;
  o.pad_h = o.pad_w = s.pad;
  return o;
}

void set_counters(benchmark::State& state, const ConvShape& s,
                  const adapt3r::nn::Conv2dOptions& o) {
  const double ho = static_cast<double>(o.out_h(s.hw)), wo = static_cast<double>(o.out_w(s.hw));
  const double flops = 2.0 * s.cout * s.cin * s.k * s.k * ho * wo;
  state.counters["GFLOPS"] =
      benchmark::Counter(flops * 1e-9, benchmark::Counter::kIsIterationInvariantRate);
  state.counters["cin"] = s.cin;
  state.counters["cout"] = s.cout;
  state.counters["k"] = s.k;
  state.counters["stride"] = s.stride;
  state.counters["pad"] = s.pad;
  state.counters["hw"] = s.hw;
  state.counters["threads"] = static_cast<double>(state.range(1));
  state.SetLabel(s.name);
}

void BM_conv2d(benchmark::State& state) {
  const ConvShape& s = kShapes[state.range(0)];
  const int threads = static_cast<int>(state.range(1));
  const auto o = options(s);
  const auto w = random_vector(static_cast<std::size_t>(o.weight_size()));
  const auto b = random_vector(static_cast<std::size_t>(s.cout));
  auto conv = adapt3r::nn::Conv2d<float>::create(adapt3r::Span<const float>(w.data(), w.size()),
                                                 adapt3r::Span<const float>(b.data(), b.size()), o);
  if (!conv) {
    state.SkipWithError("Conv2d::create failed");
    return;
  }
  const auto x = random_vector(static_cast<std::size_t>(s.cin * s.hw * s.hw));
  std::vector<float> y(static_cast<std::size_t>(s.cout * o.out_h(s.hw) * o.out_w(s.hw)));
  std::vector<float> scratch(conv.value().scratch_count(s.hw, s.hw, threads));
  adapt3r::ThreadPool pool(threads);
  for (auto _ : state) {
    conv.value().forward(x.data(), 1, s.hw, s.hw, y.data(),
                         adapt3r::Span<float>(scratch.data(), scratch.size()), &pool);
    benchmark::DoNotOptimize(y.data());
    benchmark::ClobberMemory();
  }
  set_counters(state, s, o);
}

// The alternative we measured against: materialise the [Cin·k², Ho·Wo] patch matrix, then GEMM.
void BM_conv2d_explicit_im2col(benchmark::State& state) {
  const ConvShape& s = kShapes[state.range(0)];
  const int threads = static_cast<int>(state.range(1));
  const auto o = options(s);
  const std::ptrdiff_t Ho = o.out_h(s.hw), Wo = o.out_w(s.hw), K = s.cin * s.k * s.k, N = Ho * Wo;
  const auto w = random_vector(static_cast<std::size_t>(o.weight_size()));
  auto packed =
      adapt3r::PackedMatrix<float>::pack_a(w.data(), s.cout, K, K, adapt3r::Transpose::no);
  const auto x = random_vector(static_cast<std::size_t>(s.cin * s.hw * s.hw));
  std::vector<float> cols(static_cast<std::size_t>(K * N)), y(static_cast<std::size_t>(s.cout * N));
  std::vector<float> scratch(
      adapt3r::gemm_scratch_count<float>(s.cout, N, K, threads, true, false));
  adapt3r::ThreadPool pool(threads);
  const adapt3r::GemmEpilogue<float> epi;
  for (auto _ : state) {
    for (std::ptrdiff_t c = 0; c < s.cin; ++c) {
      for (int ky = 0; ky < s.k; ++ky) {
        for (int kx = 0; kx < s.k; ++kx) {
          float* row = cols.data() + ((c * s.k + ky) * s.k + kx) * N;
          for (std::ptrdiff_t oy = 0; oy < Ho; ++oy) {
            const std::ptrdiff_t iy = oy * s.stride - s.pad + ky;
            for (std::ptrdiff_t ox = 0; ox < Wo; ++ox) {
              const std::ptrdiff_t ix = ox * s.stride - s.pad + kx;
              row[oy * Wo + ox] = (iy >= 0 && iy < s.hw && ix >= 0 && ix < s.hw)
                                      ? x[static_cast<std::size_t>((c * s.hw + iy) * s.hw + ix)]
                                      : 0.f;
            }
          }
        }
      }
    }
    adapt3r::gemm<float>(packed.value(), N, cols.data(), N, adapt3r::Transpose::no, y.data(), N,
                         epi, adapt3r::Span<float>(scratch.data(), scratch.size()), &pool);
    benchmark::DoNotOptimize(y.data());
    benchmark::ClobberMemory();
  }
  set_counters(state, s, o);
}

void all_shapes(benchmark::internal::Benchmark* b) {
  for (int threads : {1, 2}) {
    for (int i = 0; i < static_cast<int>(sizeof(kShapes) / sizeof(kShapes[0])); ++i)
      b->Args({i, threads});
  }
  b->ArgNames({"shape", "t"})->UseRealTime()->Unit(benchmark::kMicrosecond);
}

}  // namespace

// DP's ConditionalUnet1D (heads.md §4.3, chunk 16): Conv1d k3 p1 at the short lengths of its
// levels, and its Upsample1d. {cin, cout, T}; transposed = ConvTranspose1d k4 s2 p1.
struct SeqShape {
  const char* name;
  int cin, cout, T;
  bool transposed;
};
const SeqShape kSeqShapes[] = {
    {"dp.conv 256->256 T16", 256, 256, 16, false}, {"dp.conv 512->512 T8", 512, 512, 8, false},
    {"dp.conv 1024->512 T4", 1024, 512, 4, false}, {"dp.conv 2048->512 T4", 2048, 512, 4, false},
    {"dp.up 512->512 T4", 512, 512, 4, true},
};

void BM_conv1d(benchmark::State& state) {
  const SeqShape& s = kSeqShapes[state.range(0)];
  const int threads = static_cast<int>(state.range(1));
  adapt3r::ThreadPool pool(threads);
  const auto x = random_vector(static_cast<std::size_t>(s.cin * s.T));
  double flops = 0;
  if (s.transposed) {
    adapt3r::nn::ConvTranspose1dOptions o;
    o.in_channels = s.cin;
    o.out_channels = s.cout;
    o.kernel = 4;
    o.stride = 2;
    o.padding = 1;
    const auto w = random_vector(static_cast<std::size_t>(s.cin * s.cout * 4));
    auto conv = adapt3r::nn::ConvTranspose1d<float>::create(
        adapt3r::Span<const float>(w.data(), w.size()), {}, o);
    std::vector<float> y(static_cast<std::size_t>(s.cout * o.out_length(s.T)));
    std::vector<float> scratch(conv.value().scratch_count(s.T, threads));
    for (auto _ : state) {
      conv.value().forward(x.data(), 1, s.T, y.data(),
                           adapt3r::Span<float>(scratch.data(), scratch.size()), &pool);
      benchmark::DoNotOptimize(y.data());
      benchmark::ClobberMemory();
    }
    flops = 2.0 * s.cin * s.cout * 4 * s.T;
  } else {
    adapt3r::nn::Conv1dOptions o;
    o.in_channels = s.cin;
    o.out_channels = s.cout;
    o.kernel = 3;
    o.padding = 1;
    const auto w = random_vector(static_cast<std::size_t>(s.cin * s.cout * 3));
    auto conv =
        adapt3r::nn::Conv1d<float>::create(adapt3r::Span<const float>(w.data(), w.size()), {}, o);
    std::vector<float> y(static_cast<std::size_t>(s.cout * s.T));
    std::vector<float> scratch(conv.value().scratch_count(s.T, threads));
    for (auto _ : state) {
      conv.value().forward(x.data(), 1, s.T, y.data(),
                           adapt3r::Span<float>(scratch.data(), scratch.size()), &pool);
      benchmark::DoNotOptimize(y.data());
      benchmark::ClobberMemory();
    }
    flops = 2.0 * s.cin * s.cout * 3 * s.T;
  }
  state.counters["GFLOPS"] =
      benchmark::Counter(flops * 1e-9, benchmark::Counter::kIsIterationInvariantRate);
  state.counters["threads"] = threads;
  state.SetLabel(s.name);
}

void seq_shapes(benchmark::internal::Benchmark* b) {
  for (int threads : {1, 2}) {
    for (int i = 0; i < static_cast<int>(sizeof(kSeqShapes) / sizeof(kSeqShapes[0])); ++i)
      b->Args({i, threads});
  }
  b->ArgNames({"shape", "t"})->UseRealTime()->Unit(benchmark::kMicrosecond);
}

BENCHMARK(BM_conv2d)->Apply(all_shapes);
BENCHMARK(BM_conv2d_explicit_im2col)->Apply(all_shapes);
BENCHMARK(BM_conv1d)->Apply(seq_shapes);
