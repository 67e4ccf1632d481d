// SPDX-License-Identifier: MIT
// Forward passes allocate nothing: a counting global operator new (tests/support, replaced for
// this whole executable) and Eigen's malloc check, around every hot-path call, on 1 and 2 threads.
#include <doctest/doctest.h>

#include <Eigen/Core>
#include <cstddef>
#include <new>
#include <random>
#include <vector>

#include "adapt3r/compute/gemm.hpp"
#include "adapt3r/nn/activations.hpp"
#include "adapt3r/nn/attention.hpp"
#include "adapt3r/nn/conv.hpp"
#include "adapt3r/nn/embedding.hpp"
#include "adapt3r/nn/linear.hpp"
#include "adapt3r/nn/norms.hpp"
#include "adapt3r/nn/pooling.hpp"
#include "adapt3r/nn/softmax.hpp"
#include "support/allocation_counter.hpp"  // replaces operator new/delete for this executable
#include "support/vectors.hpp"

using namespace adapt3r;
using Index = std::ptrdiff_t;

namespace {
using adapt3r::test::allocations_during;
void* volatile g_sink = nullptr;
using adapt3r::test::cspan;
using adapt3r::test::span;
template <class Scalar>
std::vector<Scalar> rand_vec(std::size_t n) {
  std::mt19937 rng(1);
  return adapt3r::test::random_vector<Scalar>(n, rng);
}
}  // namespace

TEST_CASE("no_alloc: the counting operator new sees allocations (the probe works)") {
  const long n = allocations_during([] {
    // Direct operator calls escaping through a volatile pointer: no compiler may elide them
    // (a new-expression's allocation may be, and clang does).
    g_sink = ::operator new(64);
    ::operator delete(g_sink);
    g_sink = ::operator new(64, std::align_val_t(64));
    ::operator delete(g_sink, std::align_val_t(64));
  });
  CHECK(n == 2);
}

TEST_CASE_TEMPLATE(
    "no_alloc: gemm, Linear, convolutions, norms, attention, softmax, pooling and "
    "embedding forward passes never allocate",
    Scalar, float, double) {
  for (int threads : {1, 2}) {
    CAPTURE(threads);
    ThreadPool pool(threads);
    // GEMM at the pooling's 512x256 . 256x256 (Eigen's product allocates here).
    const Index M = 512, N = 256, K = 256;
    const auto A = rand_vec<Scalar>(M * K), B = rand_vec<Scalar>(K * N);
    std::vector<Scalar> C(M * N), gs(gemm_scratch_count<Scalar>(M, N, K, threads));
    CHECK(allocations_during([&] {
            gemm<Scalar>(M, N, K, A.data(), K, Transpose::no, B.data(), N, Transpose::no, C.data(),
                         N, GemmEpilogue<Scalar>{}, span(gs), &pool);
          }) == 0);

    auto lin = nn::Linear<Scalar>::create(cspan(B), {}, K, N).value();
    std::vector<Scalar> ls(lin.scratch_count(M, threads));
    CHECK(allocations_during([&] {
            lin.forward(A.data(), M, C.data(), span(ls), &pool, nn::Activation::gelu_tanh);
          }) == 0);

    nn::Conv2dOptions o;
    o.in_channels = 32;
    o.out_channels = 64;
    o.kernel_h = o.kernel_w = 3;
    o.pad_h = o.pad_w = 1;
    const auto wc = rand_vec<Scalar>(static_cast<std::size_t>(o.weight_size()));
    const auto bias = rand_vec<Scalar>(64);
    auto conv = nn::Conv2d<Scalar>::create(cspan(wc), cspan(bias), o).value();
    const auto x = rand_vec<Scalar>(32 * 24 * 24);
    std::vector<Scalar> y(64 * 24 * 24), cs(conv.scratch_count(24, 24, threads));
    CHECK(allocations_during([&] {
            conv.forward(x.data(), 1, 24, 24, y.data(), span(cs), &pool, nn::Activation::relu);
          }) == 0);

    nn::ConvTranspose1dOptions to;
    to.in_channels = 32;
    to.out_channels = 16;
    to.kernel = 4;
    to.stride = 2;
    to.padding = 1;
    auto up =
        nn::ConvTranspose1d<Scalar>::create(cspan(rand_vec<Scalar>(32 * 16 * 4)), {}, to).value();
    std::vector<Scalar> uy(16 * 16), us(up.scratch_count(8, threads));
    nn::Conv1dOptions c1;
    c1.in_channels = 32;
    c1.out_channels = 32;
    c1.kernel = 3;
    c1.stride = 2;
    c1.padding = 1;
    auto down = nn::Conv1d<Scalar>::create(cspan(rand_vec<Scalar>(32 * 32 * 3)), {}, c1).value();
    std::vector<Scalar> dy(32 * 4), ds(down.scratch_count(8, threads));
    CHECK(allocations_during([&] {
            up.forward(x.data(), 1, 8, uy.data(), span(us), &pool);
            down.forward(x.data(), 1, 8, dy.data(), span(ds), &pool, nn::Activation::mish);
          }) == 0);

    const auto g = rand_vec<Scalar>(256);
    auto ln = nn::LayerNorm<Scalar>::create(256, cspan(g), cspan(g)).value();
    auto gn = nn::GroupNorm<Scalar>::create(8, 64, {}, {}).value();
    CHECK(allocations_during([&] {
            ln.forward(C.data(), 16, C.data());
            gn.forward(y.data(), 1, 24 * 24, y.data());
            nn::apply_activation(nn::Activation::gelu_erf, span(C));
            nn::apply_activation(nn::Activation::silu, span(C));
          }) == 0);

    const Index E = 64, L = 16, S = 40;
    auto mha = nn::MultiheadAttention<Scalar>::create(cspan(rand_vec<Scalar>(3 * E * E)), {},
                                                      cspan(rand_vec<Scalar>(E * E)), {}, E, 8)
                   .value();
    std::vector<Scalar> ms(mha.scratch_count(L, S, threads)), my(L * E);
    bool kpm[S] = {};
    kpm[3] = true;
    nn::AttentionMasks masks;
    masks.key_padding = kpm;
    Status st = Status::invalid_argument;
    CHECK(allocations_during([&] {
            st = mha.forward(A.data(), L, B.data(), B.data(), S, my.data(), masks, span(ms), &pool);
          }) == 0);
    CHECK(st == Status::ok);

    auto emb = nn::Embedding<Scalar>::create(cspan(g), 16, 16).value();
    const std::vector<std::int64_t> idx = {1, 5, 15};
    std::vector<Scalar> ey(48), py(64 * 12 * 12);
    CHECK(allocations_during([&] {
            st = emb.forward(cspan(idx), span(ey));
            nn::avg_pool2d(y.data(), 64, 24, 24, nn::Pool2dOptions{2, 2, 0}, py.data());
            nn::avg_pool2d(y.data(), 64, 24, 24, nn::Pool2dOptions{2, 2, 0}, py.data(), &pool);
            (void)nn::softmax_rows(C.data(), 8, 256, 256);
          }) == 0);
    CHECK(st == Status::ok);
  }
}
