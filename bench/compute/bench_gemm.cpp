// SPDX-License-Identifier: MIT
// GEMM throughput: ours (packed on the fly, and with B prepacked as Linear does) vs Eigen's
// product vs OpenBLAS SGEMM, on the shapes the models use, 1 and 2 threads.
//
// Shapes (M×K · K×N): 1024³ (the GEMM peak), the pooling MLPs 512×180·180×256 and
// 512×256·256×256, a head's 16×256·256×1024, and the backbone's convolutions as im2col GEMMs
// (Cout × Cin·k² · Cin·k² × Ho·Wo, encoder.md §3.2 on 128×128 input).
#include <benchmark/benchmark.h>

#include <Eigen/Core>
#include <random>
#include <vector>

#include "adapt3r/compute/gemm.hpp"

#if ADAPT3R_BENCH_OPENBLAS
#  include <cblas.h>
#endif
#if defined(_OPENMP)
#  include <omp.h>
#endif

namespace {

using adapt3r::GemmEpilogue;
using adapt3r::PackedMatrix;
using adapt3r::Span;
using adapt3r::ThreadPool;
using adapt3r::Transpose;

struct Problem {
  std::ptrdiff_t M, N, K;
};

template <class Scalar>
std::vector<Scalar> random_vector(std::size_t n) {
  std::mt19937 rng(42);
  std::uniform_real_distribution<float> u(-1.f, 1.f);
  std::vector<Scalar> v(n);
  for (auto& x : v) x = static_cast<Scalar>(u(rng));
  return v;
}

void set_counters(benchmark::State& state, const Problem& p) {
  state.counters["GFLOPS"] = benchmark::Counter(2.0 * static_cast<double>(p.M * p.N * p.K) * 1e-9,
                                                benchmark::Counter::kIsIterationInvariantRate);
  state.counters["threads"] = static_cast<double>(state.range(3));
}

Problem problem(const benchmark::State& state) {
  return {state.range(0), state.range(1), state.range(2)};
}

template <class Scalar>
void BM_ours(benchmark::State& state) {
  const Problem p = problem(state);
  const int threads = static_cast<int>(state.range(3));
  const auto A = random_vector<Scalar>(static_cast<std::size_t>(p.M * p.K));
  const auto B = random_vector<Scalar>(static_cast<std::size_t>(p.K * p.N));
  std::vector<Scalar> C(static_cast<std::size_t>(p.M * p.N));
  std::vector<Scalar> scratch(adapt3r::gemm_scratch_count<Scalar>(p.M, p.N, p.K, threads));
  ThreadPool pool(threads);
  const GemmEpilogue<Scalar> epi;
  for (auto _ : state) {
    adapt3r::gemm<Scalar>(p.M, p.N, p.K, A.data(), p.K, Transpose::no, B.data(), p.N, Transpose::no,
                          C.data(), p.N, epi, Span<Scalar>(scratch.data(), scratch.size()), &pool);
    benchmark::DoNotOptimize(C.data());
    benchmark::ClobberMemory();
  }
  set_counters(state, p);
}

template <class Scalar>
void BM_ours_prepacked_b(benchmark::State& state) {
  const Problem p = problem(state);
  const int threads = static_cast<int>(state.range(3));
  const auto A = random_vector<Scalar>(static_cast<std::size_t>(p.M * p.K));
  const auto B = random_vector<Scalar>(static_cast<std::size_t>(p.K * p.N));
  auto packed = PackedMatrix<Scalar>::pack_b(B.data(), p.K, p.N, p.N, Transpose::no);
  if (!packed) {
    state.SkipWithError("pack_b failed");
    return;
  }
  std::vector<Scalar> C(static_cast<std::size_t>(p.M * p.N));
  std::vector<Scalar> scratch(
      adapt3r::gemm_scratch_count<Scalar>(p.M, p.N, p.K, threads, false, true));
  ThreadPool pool(threads);
  const GemmEpilogue<Scalar> epi;
  for (auto _ : state) {
    adapt3r::gemm<Scalar>(p.M, A.data(), p.K, Transpose::no, packed.value(), C.data(), p.N, epi,
                          Span<Scalar>(scratch.data(), scratch.size()), &pool);
    benchmark::DoNotOptimize(C.data());
    benchmark::ClobberMemory();
  }
  set_counters(state, p);
}

template <class Scalar>
void BM_eigen(benchmark::State& state) {
  using Mat = Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  const Problem p = problem(state);
  const int threads = static_cast<int>(state.range(3));
#if defined(_OPENMP)
  Eigen::setNbThreads(threads);
#else
  if (threads > 1) {
    state.SkipWithError("Eigen built without OpenMP: single-threaded only");
    return;
  }
#endif
  const auto a = random_vector<Scalar>(static_cast<std::size_t>(p.M * p.K));
  const auto b = random_vector<Scalar>(static_cast<std::size_t>(p.K * p.N));
  const Mat A = Eigen::Map<const Mat>(a.data(), p.M, p.K);
  const Mat B = Eigen::Map<const Mat>(b.data(), p.K, p.N);
  Mat C(p.M, p.N);
  for (auto _ : state) {
    C.noalias() = A * B;
    benchmark::DoNotOptimize(C.data());
    benchmark::ClobberMemory();
  }
  set_counters(state, p);
#if defined(_OPENMP)
  Eigen::setNbThreads(1);
#endif
}

#if ADAPT3R_BENCH_OPENBLAS
template <class Scalar>
void BM_openblas(benchmark::State& state) {
  const Problem p = problem(state);
  openblas_set_num_threads(static_cast<int>(state.range(3)));
  const auto A = random_vector<Scalar>(static_cast<std::size_t>(p.M * p.K));
  const auto B = random_vector<Scalar>(static_cast<std::size_t>(p.K * p.N));
  std::vector<Scalar> C(static_cast<std::size_t>(p.M * p.N));
  const auto M = static_cast<blasint>(p.M), N = static_cast<blasint>(p.N),
             K = static_cast<blasint>(p.K);
  for (auto _ : state) {
    if constexpr (std::is_same_v<Scalar, float>) {
      cblas_sgemm(CblasRowMajor, CblasNoTrans, CblasNoTrans, M, N, K, 1.f, A.data(), K, B.data(), N,
                  0.f, C.data(), N);
    } else {
      cblas_dgemm(CblasRowMajor, CblasNoTrans, CblasNoTrans, M, N, K, 1.0, A.data(), K, B.data(), N,
                  0.0, C.data(), N);
    }
    benchmark::DoNotOptimize(C.data());
    benchmark::ClobberMemory();
  }
  set_counters(state, p);
  openblas_set_num_threads(1);
}
#endif

// {M, N, K} for each shape, named in the comment as the model uses it.
const Problem kShapes[] = {
    {1024, 1024, 1024},  // GEMM peak
    {512, 256, 180},     // pooling K/V MLP layer 0 (512 points, 180 -> 256)
    {512, 256, 256},     // pooling K/V MLP layers 1-3
    {16, 1024, 256},     // head FFN (16 tokens, 256 -> 1024)
    {32, 4096, 27},      // stem conv1 3->32 s2, 64x64 out
    {32, 4096, 288},     // stem conv2 32->32 3x3, 64x64
    {64, 4096, 288},     // stem conv3 32->64 3x3, 64x64
    {64, 1024, 64},      // layer1.0 conv1 1x1 64->64, 32x32
    {64, 1024, 576},     // layer1 conv2 3x3 64->64, 32x32
    {256, 1024, 64},     // layer1 conv3 / downsample 1x1 64->256
    {64, 1024, 256},     // layer1.1-2 conv1 1x1 256->64
    {60, 1024, 540},     // FPN layer 3x3 60->60
};

void shapes(benchmark::internal::Benchmark* b) {
  for (int threads : {1, 2}) {
    for (const Problem& p : kShapes) b->Args({p.M, p.N, p.K, threads});
  }
  b->ArgNames({"M", "N", "K", "t"})->UseRealTime()->Unit(benchmark::kMicrosecond);
}

void peak_only(benchmark::internal::Benchmark* b) {
  for (int threads : {1, 2}) b->Args({1024, 1024, 1024, threads});
  b->ArgNames({"M", "N", "K", "t"})->UseRealTime()->Unit(benchmark::kMicrosecond);
}

}  // namespace

BENCHMARK_TEMPLATE(BM_ours, float)->Apply(shapes);
BENCHMARK_TEMPLATE(BM_ours_prepacked_b, float)->Apply(shapes);
BENCHMARK_TEMPLATE(BM_eigen, float)->Apply(shapes);
#if ADAPT3R_BENCH_OPENBLAS
BENCHMARK_TEMPLATE(BM_openblas, float)->Apply(shapes);
#endif
BENCHMARK_TEMPLATE(BM_ours, double)->Apply(peak_only);
BENCHMARK_TEMPLATE(BM_eigen, double)->Apply(peak_only);
#if ADAPT3R_BENCH_OPENBLAS
BENCHMARK_TEMPLATE(BM_openblas, double)->Apply(peak_only);
#endif
