// SPDX-License-Identifier: MIT
// StreamedMatrix (the weight-streaming GEMM for few columns): against a long-double oracle, every
// epilogue, bitwise identity across thread counts and column groupings, exact widening of every
// bfloat16 and binary16 pattern through the vectorised load.
#include <doctest/doctest.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <random>
#include <vector>

#include "adapt3r/compute/streamed_gemm.hpp"
#include "adapt3r/core/float16.hpp"
#include "support/vectors.hpp"

using namespace adapt3r;
using Index = std::ptrdiff_t;
using adapt3r::test::random_vector;

namespace {

// B [K, N] k-major, copied into the padded layout run() reads (padding filled with `pad`).
template <class Scalar>
std::vector<Scalar> padded_b(const std::vector<Scalar>& b, Index K, Index N,
                             Scalar pad = Scalar(0)) {
  const Index ld = StreamedMatrix<Scalar>::padded_columns(N);
  std::vector<Scalar> out(static_cast<std::size_t>(K * ld), pad);
  for (Index k = 0; k < K; ++k)
    for (Index n = 0; n < N; ++n)
      out[static_cast<std::size_t>(k * ld + n)] = b[static_cast<std::size_t>(k * N + n)];
  return out;
}

template <class Scalar>
std::vector<Scalar> run(const StreamedMatrix<Scalar>& w, const std::vector<Scalar>& bp, Index N,
                        const GemmEpilogue<Scalar>& epi, ThreadPool* pool, std::vector<Scalar> c) {
  w.run(N, bp.data(), StreamedMatrix<Scalar>::padded_columns(N), c.data(), N, epi, pool);
  return c;
}

template <class Scalar>
bool bitwise_equal(const std::vector<Scalar>& a, const std::vector<Scalar>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(Scalar)) == 0;
}

}  // namespace

TEST_CASE("streamed gemm: padded_columns rounds to 1, 2, 4, 8 and then to multiples of 8") {
  const Index expected[][2] = {{0, 1}, {1, 1},  {2, 2},   {3, 4},   {5, 8},
                               {8, 8}, {9, 16}, {16, 16}, {17, 24}, {33, 40}};
  for (const auto& e : expected) CHECK(StreamedMatrix<float>::padded_columns(e[0]) == e[1]);
}

TEST_CASE_TEMPLATE("streamed gemm: every shape and epilogue matches a long-double oracle", Scalar,
                   float, double) {
  std::mt19937 rng(17);
  constexpr int P = StreamedMatrix<Scalar>::Blocking::P;
  const Index Ms[] = {1, P - 1, P, P + 1, 3 * P + 5};
  const Index Ks[] = {0, 1, 3, 127, 128, 129, 300};
  const Index Ns[] = {1, 2, 3, 5, 8, 9, 10, 12, 16, 17, 19, 33, 40};
  for (const Index M : Ms)
    for (const Index K : Ks)
      for (const Index N : Ns)
        for (int form = 0; form < 3; ++form) {
          CAPTURE(M);
          CAPTURE(K);
          CAPTURE(N);
          CAPTURE(form);
          const auto W = random_vector<Scalar>(static_cast<std::size_t>(M * K), rng);
          const auto b = random_vector<Scalar>(static_cast<std::size_t>(K * N), rng);
          const auto c0 = random_vector<Scalar>(static_cast<std::size_t>(M * N), rng);
          const auto rb = random_vector<Scalar>(static_cast<std::size_t>(M), rng);
          const auto cb = random_vector<Scalar>(static_cast<std::size_t>(N), rng);
          GemmEpilogue<Scalar> epi;
          epi.accumulate = form >= 1;
          epi.row_bias = form >= 1 ? rb.data() : nullptr;
          epi.col_bias = form == 2 ? cb.data() : nullptr;
          epi.activation = form == 2 ? GemmActivation::relu : GemmActivation::none;
          auto w = StreamedMatrix<Scalar>::create(W.data(), M, K, K, Transpose::no,
                                                  StreamedFormat::full);
          REQUIRE(w.ok());
          const auto c = run(w.value(), padded_b(b, K, N), N, epi, nullptr, c0);
          const long double eps = std::numeric_limits<Scalar>::epsilon();
          int bad = 0;
          for (Index m = 0; m < M; ++m)
            for (Index n = 0; n < N; ++n) {
              long double s = 0, mag = 0;
              for (Index k = 0; k < K; ++k) {
                const long double p =
                    static_cast<long double>(W[static_cast<std::size_t>(m * K + k)]) *
                    static_cast<long double>(b[static_cast<std::size_t>(k * N + n)]);
                s += p;
                mag += std::fabs(p);
              }
              const auto i = static_cast<std::size_t>(m * N + n);
              if (epi.accumulate) s += c0[i];
              if (epi.row_bias) s += rb[static_cast<std::size_t>(m)];
              if (epi.col_bias) s += cb[static_cast<std::size_t>(n)];
              if (epi.activation == GemmActivation::relu && s < 0) s = 0;
              const long double tol =
                  4 * eps * (mag + std::fabs(s) + 1) * (1 + static_cast<long double>(K) / 64);
              if (std::fabs(static_cast<long double>(c[i]) - s) > tol) ++bad;
            }
          CHECK(bad == 0);
        }
}

TEST_CASE_TEMPLATE(
    "streamed gemm: results are bitwise independent of threads, of N and of B's padding values",
    Scalar, float, double) {
  std::mt19937 rng(5);
  constexpr int P = StreamedMatrix<Scalar>::Blocking::P;
  const Index M = 7 * P + 3, K = 517, N = 37;
  const auto W = random_vector<Scalar>(static_cast<std::size_t>(M * K), rng);
  const auto b = random_vector<Scalar>(static_cast<std::size_t>(K * N), rng);
  auto w = StreamedMatrix<Scalar>::create(W.data(), M, K, K, Transpose::no, StreamedFormat::full);
  REQUIRE(w.ok());
  const GemmEpilogue<Scalar> epi;
  const std::vector<Scalar> zero(static_cast<std::size_t>(M * N));
  const auto one = run(w.value(), padded_b(b, K, N), N, epi, nullptr, zero);
  for (const int t : {1, 2, 3, 5}) {
    ThreadPool pool(t);
    CHECK_MESSAGE(bitwise_equal(run(w.value(), padded_b(b, K, N), N, epi, &pool, zero), one),
                  "threads " << t);
  }
  // Garbage (even NaN) in the padding never reaches C.
  const auto nan = std::numeric_limits<Scalar>::quiet_NaN();
  CHECK(bitwise_equal(run(w.value(), padded_b(b, K, N, nan), N, epi, nullptr, zero), one));
  // Columns [first, first + count) alone give the same bits as in the run of all 37.
  const auto differing = [&](Index first, Index count, ThreadPool* pool) {
    std::vector<Scalar> bn(static_cast<std::size_t>(K * count));
    for (Index k = 0; k < K; ++k) {
      for (Index j = 0; j < count; ++j)
        bn[static_cast<std::size_t>(k * count + j)] =
            b[static_cast<std::size_t>(k * N + first + j)];
    }
    const std::vector<Scalar> zero_n(static_cast<std::size_t>(M * count));
    const auto cn = run(w.value(), padded_b(bn, K, count), count, epi, pool, zero_n);
    int differ = 0;
    for (Index m = 0; m < M; ++m) {
      for (Index j = 0; j < count; ++j)
        differ +=
            std::memcmp(&cn[static_cast<std::size_t>(m * count + j)],
                        &one[static_cast<std::size_t>(m * N + first + j)], sizeof(Scalar)) != 0;
    }
    return differ;
  };
  // One column (other register-tile widths, one column block).
  for (const Index n : {Index(0), Index(9), Index(36)})
    CHECK_MESSAGE(differing(n, 1, nullptr) == 0, "column " << n);
  // Past 8 columns, the last 1 to 4 in a narrower tile (9 to 12: 8 + 1, 2, 4, 4).
  for (const Index n : {Index(9), Index(10), Index(11), Index(12)})
    CHECK_MESSAGE(differing(3, n, nullptr) == 0, n << " columns");
  // A few columns (four or two panels side by side, quad_group and paired_group) on any thread
  // count. 8 panels: the threads' ranges group them differently (odd ranges end on a single
  // panel).
  for (const Index n : {Index(2), Index(3), Index(4)}) {
    for (const int t : {1, 3}) {
      ThreadPool pool(t);
      CHECK_MESSAGE(differing(5, n, &pool) == 0, n << " columns, threads " << t);
    }
  }
}

TEST_CASE_TEMPLATE("streamed gemm: Transpose::yes packs the transpose of the stored matrix", Scalar,
                   float, double) {
  std::mt19937 rng(9);
  const Index M = 45, K = 70, N = 3;
  const auto W = random_vector<Scalar>(static_cast<std::size_t>(M * K), rng);
  std::vector<Scalar> Wt(W.size());
  for (Index m = 0; m < M; ++m)
    for (Index k = 0; k < K; ++k)
      Wt[static_cast<std::size_t>(k * M + m)] = W[static_cast<std::size_t>(m * K + k)];
  const auto b = padded_b(random_vector<Scalar>(static_cast<std::size_t>(K * N), rng), K, N);
  auto a = StreamedMatrix<Scalar>::create(W.data(), M, K, K, Transpose::no, StreamedFormat::full);
  auto t = StreamedMatrix<Scalar>::create(Wt.data(), M, K, M, Transpose::yes, StreamedFormat::full);
  REQUIRE(a.ok());
  REQUIRE(t.ok());
  const std::vector<Scalar> zero(static_cast<std::size_t>(M * N));
  CHECK(bitwise_equal(run(a.value(), b, N, {}, nullptr, zero),
                      run(t.value(), b, N, {}, nullptr, zero)));
}

TEST_CASE_TEMPLATE(
    "streamed gemm: 16-bit storage equals full storage of the rounded weights, bit for bit", Scalar,
    float, double) {
  // N = 1 and 2 run four panels side by side, then two, then one; N = 4 pairs; 5 and 16 one panel
  // at a time. M = 200 is 7 panels of 32 rows (13 of 16), the last one partial.
  std::mt19937 rng(23);
  const Index M = 200, K = 300;
  const auto W = random_vector<Scalar>(static_cast<std::size_t>(M * K), rng);
  for (const Index N : {1, 2, 4, 5, 16}) {
    CAPTURE(N);
    const auto b = padded_b(random_vector<Scalar>(static_cast<std::size_t>(K * N), rng), K, N);
    const std::vector<Scalar> zero(static_cast<std::size_t>(M * N));
    for (const StreamedFormat f : {StreamedFormat::bfloat16, StreamedFormat::float16}) {
      const bool brain = f == StreamedFormat::bfloat16;
      std::vector<Scalar> rounded(W.size());
      for (std::size_t i = 0; i < W.size(); ++i) {
        const auto v = static_cast<float>(W[i]);
        rounded[i] = static_cast<Scalar>(brain ? bfloat16_bits_to_float(float_to_bfloat16_bits(v))
                                               : half_bits_to_float(float_to_half_bits(v)));
      }
      auto h = StreamedMatrix<Scalar>::create(W.data(), M, K, K, Transpose::no, f);
      auto r = StreamedMatrix<Scalar>::create(rounded.data(), M, K, K, Transpose::no,
                                              StreamedFormat::full);
      REQUIRE(h.ok());
      REQUIRE(r.ok());
      CHECK(h.value().bytes() * sizeof(Scalar) == r.value().bytes() * sizeof(std::uint16_t));
      CHECK_MESSAGE(bitwise_equal(run(h.value(), b, N, {}, nullptr, zero),
                                  run(r.value(), b, N, {}, nullptr, zero)),
                    (brain ? "bfloat16" : "float16"));
    }
  }
}

TEST_CASE(
    "streamed gemm: the vectorised widening is exact for all 65536 bfloat16 and binary16 "
    "patterns") {
  // W is one column of every pattern (as floats, exactly representable in its format); C = W · [1].
  const Index M = 65536;
  for (const StreamedFormat f : {StreamedFormat::bfloat16, StreamedFormat::float16}) {
    const bool brain = f == StreamedFormat::bfloat16;
    std::vector<float> W(static_cast<std::size_t>(M));
    for (Index h = 0; h < M; ++h) {
      const auto bits = static_cast<std::uint16_t>(h);
      W[static_cast<std::size_t>(h)] =
          brain ? bfloat16_bits_to_float(bits) : half_bits_to_float(bits);
    }
    auto w = StreamedMatrix<float>::create(W.data(), M, 1, 1, Transpose::no, f);
    REQUIRE(w.ok());
    const std::vector<float> one{1.0f};
    std::vector<float> c(static_cast<std::size_t>(M));
    w.value().run(1, one.data(), 1, c.data(), 1, {}, nullptr);
    int bad = 0;
    for (std::size_t i = 0; i < c.size(); ++i) {
      // The running sum starts at +0, so −0 comes out as +0; every other pattern keeps its bits.
      const bool same = std::isnan(W[i]) ? std::isnan(c[i])
                        : W[i] == 0.0f   ? c[i] == 0.0f
                                         : std::memcmp(&c[i], &W[i], sizeof(float)) == 0;
      if (!same) ++bad;
    }
    CHECK_MESSAGE(bad == 0, (brain ? "bfloat16" : "float16"));
  }
}

TEST_CASE("streamed gemm: a bad shape or leading dimension is an error, not a crash") {
  const std::vector<float> w(12, 1.0f);
  CHECK_FALSE(
      StreamedMatrix<float>::create(w.data(), -1, 3, 3, Transpose::no, StreamedFormat::full).ok());
  CHECK_FALSE(
      StreamedMatrix<float>::create(w.data(), 4, 3, 2, Transpose::no, StreamedFormat::full).ok());
  CHECK_FALSE(
      StreamedMatrix<float>::create(nullptr, 4, 3, 3, Transpose::no, StreamedFormat::full).ok());
  auto e =
      StreamedMatrix<float>::create(w.data(), 0, 0, 0, Transpose::no, StreamedFormat::bfloat16);
  REQUIRE(e.ok());
  CHECK(e.value().bytes() == 0);
}
