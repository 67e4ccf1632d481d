// SPDX-License-Identifier: MIT
// gemm: against a naive long-double oracle, every operand form and epilogue, and bitwise
// identity across thread counts.
#include <doctest/doctest.h>

#include <cmath>
#include <cstring>
#include <random>
#include <vector>

#include "adapt3r/compute/gemm.hpp"
#include "support/vectors.hpp"

using namespace adapt3r;
using Index = std::ptrdiff_t;

namespace {

using adapt3r::test::random_vector;

// op(A)[m,k] for a row-major stored matrix with leading dimension ld.
template <class Scalar>
Scalar at(const std::vector<Scalar>& X, Index ld, Transpose t, Index r, Index c) {
  return t == Transpose::no ? X[static_cast<std::size_t>(r * ld + c)]
                            : X[static_cast<std::size_t>(c * ld + r)];
}

struct Case {
  Index M, N, K;
  Transpose ta, tb;
};

// Checks C against a long-double oracle; the bound is a few ulps of Σ|a||b| per element.
template <class Scalar>
void check_against_oracle(const Case& c, const std::vector<Scalar>& A, Index lda,
                          const std::vector<Scalar>& B, Index ldb, const std::vector<Scalar>& C0,
                          const std::vector<Scalar>& C, Index ldc,
                          const GemmEpilogue<Scalar>& epi) {
  const long double eps = std::numeric_limits<Scalar>::epsilon();
  for (Index m = 0; m < c.M; ++m) {
    for (Index n = 0; n < c.N; ++n) {
      long double s = 0, mag = 0;
      for (Index k = 0; k < c.K; ++k) {
        const long double p = static_cast<long double>(at(A, lda, c.ta, m, k)) *
                              static_cast<long double>(at(B, ldb, c.tb, k, n));
        s += p;
        mag += std::fabs(p);
      }
      const std::size_t ic = static_cast<std::size_t>(m * ldc + n);
      if (epi.accumulate) s += C0[ic];
      if (epi.row_bias) s += epi.row_bias[m];
      if (epi.col_bias) s += epi.col_bias[n];
      if (epi.activation == GemmActivation::relu && s < 0) s = 0;
      const long double tol =
          4 * eps * (mag + std::fabs(s) + 1) * (1 + static_cast<long double>(c.K) / 64);
      if (std::fabs(static_cast<long double>(C[ic]) - s) > tol) {
        CAPTURE(m);
        CAPTURE(n);
        CHECK(static_cast<double>(C[ic]) == doctest::Approx(static_cast<double>(s)));
        return;
      }
    }
  }
}

template <class Scalar>
std::vector<Case> cases() {
  using B = GemmBlocking<Scalar>;
  const Index mr = B::MR, nr = B::NR, kc = B::KC, mc = B::MC;
  return {
      {1, 1, 1, Transpose::no, Transpose::no},
      {7, 13, 5, Transpose::no, Transpose::no},
      {mr, nr, 3, Transpose::no, Transpose::yes},
      {mr + 1, nr + 1, kc + 1, Transpose::yes, Transpose::no},
      {mc + 3, 2 * nr - 1, 2 * kc + 7, Transpose::yes, Transpose::yes},
      {2 * mc + 5, 3, 17, Transpose::no, Transpose::yes},
      {3, B::NC + 2 * nr + 5, 9, Transpose::no, Transpose::no},
      // Short products (M <= MR / 2) run half-height A panels: the prepacked comparison below
      // checks them against full-height panels bit for bit, over several K blocks.
      {mr / 2, 2 * nr + 3, 2 * kc + 5, Transpose::yes, Transpose::no},
  };
}

}  // namespace

TEST_CASE_TEMPLATE(
    "gemm: matches a long-double oracle for every transpose combination and edge size", Scalar,
    float, double) {
  std::mt19937 rng(7);
  for (const Case& c : cases<Scalar>()) {
    CAPTURE(c.M);
    CAPTURE(c.N);
    CAPTURE(c.K);
    // Leading dimensions wider than the matrices, so row strides are really used.
    const Index lda = (c.ta == Transpose::no ? c.K : c.M) + 3;
    const Index ldb = (c.tb == Transpose::no ? c.N : c.K) + 2;
    const Index ldc = c.N + 1;
    const auto A = random_vector<Scalar>(
        static_cast<std::size_t>(lda * (c.ta == Transpose::no ? c.M : c.K)), rng);
    const auto B = random_vector<Scalar>(
        static_cast<std::size_t>(ldb * (c.tb == Transpose::no ? c.K : c.N)), rng);
    const auto C0 = random_vector<Scalar>(static_cast<std::size_t>(ldc * c.M), rng);
    const auto rb = random_vector<Scalar>(static_cast<std::size_t>(c.M), rng);
    const auto cb = random_vector<Scalar>(static_cast<std::size_t>(c.N), rng);
    std::vector<Scalar> scratch(gemm_scratch_count<Scalar>(c.M, c.N, c.K, 1));

    GemmEpilogue<Scalar> plain;
    GemmEpilogue<Scalar> full;
    full.accumulate = true;
    full.row_bias = rb.data();
    full.col_bias = cb.data();
    full.activation = GemmActivation::relu;
    for (const auto* epi : {&plain, &full}) {
      auto C = C0;
      gemm<Scalar>(c.M, c.N, c.K, A.data(), lda, c.ta, B.data(), ldb, c.tb, C.data(), ldc, *epi,
                   Span<Scalar>(scratch.data(), scratch.size()));
      check_against_oracle(c, A, lda, B, ldb, C0, C, ldc, *epi);
      // Padding columns of C (beyond N) are never written.
      for (Index m = 0; m < c.M; ++m) {
        CHECK(C[static_cast<std::size_t>(m * ldc + c.N)] ==
              C0[static_cast<std::size_t>(m * ldc + c.N)]);
      }
    }
  }
}

TEST_CASE_TEMPLATE("gemm: a prepacked operand gives bitwise the same result as packing on the fly",
                   Scalar, float, double) {
  std::mt19937 rng(11);
  for (const Case& c : cases<Scalar>()) {
    CAPTURE(c.M);
    CAPTURE(c.N);
    CAPTURE(c.K);
    const Index lda = c.ta == Transpose::no ? c.K : c.M;
    const Index ldb = c.tb == Transpose::no ? c.N : c.K;
    const auto A = random_vector<Scalar>(static_cast<std::size_t>(c.M * c.K), rng);
    const auto B = random_vector<Scalar>(static_cast<std::size_t>(c.K * c.N), rng);
    const auto cb = random_vector<Scalar>(static_cast<std::size_t>(c.N), rng);
    const auto rb = random_vector<Scalar>(static_cast<std::size_t>(c.M), rng);
    const auto C0 = random_vector<Scalar>(static_cast<std::size_t>(c.M * c.N), rng);
    // The whole epilogue: prepacked B stores full tiles from registers, the other forms through
    // the acc buffer, and both must do the same operations in the same order.
    GemmEpilogue<Scalar> epi;
    epi.accumulate = true;
    epi.row_bias = rb.data();
    epi.col_bias = cb.data();
    epi.activation = GemmActivation::relu;
    std::vector<Scalar> scratch(gemm_scratch_count<Scalar>(c.M, c.N, c.K, 1));
    const Span<Scalar> s(scratch.data(), scratch.size());
    std::vector<Scalar> ref(C0), pa(C0), pb(C0);
    gemm<Scalar>(c.M, c.N, c.K, A.data(), lda, c.ta, B.data(), ldb, c.tb, ref.data(), c.N, epi, s);

    auto packed_a = PackedMatrix<Scalar>::pack_a(A.data(), c.M, c.K, lda, c.ta);
    auto packed_b = PackedMatrix<Scalar>::pack_b(B.data(), c.K, c.N, ldb, c.tb);
    REQUIRE(packed_a.ok());
    REQUIRE(packed_b.ok());
    std::vector<Scalar> small_a(gemm_scratch_count<Scalar>(c.M, c.N, c.K, 1, true, false));
    std::vector<Scalar> small_b(gemm_scratch_count<Scalar>(c.M, c.N, c.K, 1, false, true));
    gemm<Scalar>(packed_a.value(), c.N, B.data(), ldb, c.tb, pa.data(), c.N, epi,
                 Span<Scalar>(small_a.data(), small_a.size()));
    gemm<Scalar>(c.M, A.data(), lda, c.ta, packed_b.value(), pb.data(), c.N, epi,
                 Span<Scalar>(small_b.data(), small_b.size()));
    CHECK(std::memcmp(ref.data(), pa.data(), ref.size() * sizeof(Scalar)) == 0);
    CHECK(std::memcmp(ref.data(), pb.data(), ref.size() * sizeof(Scalar)) == 0);
  }
}

TEST_CASE_TEMPLATE("gemm: results are bitwise identical for 1, 2, 3 and 4 threads", Scalar, float,
                   double) {
  std::mt19937 rng(13);
  // Shapes that split over rows (M large), over columns (N large), with several K blocks and
  // with half-height panels (M = 4); all at least kGemmParallelMinMacs, so that they do split.
  const std::vector<Case> shapes = {{512, 256, 180, Transpose::no, Transpose::yes},
                                    {16, 1024, 256, Transpose::no, Transpose::yes},
                                    {64, 1000, 577, Transpose::no, Transpose::no},
                                    {37, 41, 400, Transpose::yes, Transpose::no},
                                    {4, 1024, 300, Transpose::no, Transpose::yes}};
  for (const Case& c : shapes) {
    CAPTURE(c.M);
    CAPTURE(c.N);
    REQUIRE(c.M * c.N * c.K >= adapt3r::detail::kGemmParallelMinMacs);
    const Index lda = c.ta == Transpose::no ? c.K : c.M;
    const Index ldb = c.tb == Transpose::no ? c.N : c.K;
    const auto A = random_vector<Scalar>(static_cast<std::size_t>(c.M * c.K), rng);
    const auto B = random_vector<Scalar>(static_cast<std::size_t>(c.K * c.N), rng);
    const auto rb = random_vector<Scalar>(static_cast<std::size_t>(c.M), rng);
    GemmEpilogue<Scalar> epi;
    epi.row_bias = rb.data();
    epi.activation = GemmActivation::relu;
    auto packed_b = PackedMatrix<Scalar>::pack_b(B.data(), c.K, c.N, ldb, c.tb);
    REQUIRE(packed_b.ok());
    std::vector<Scalar> ref, ref_packed;
    for (int threads = 1; threads <= 4; ++threads) {
      CAPTURE(threads);
      ThreadPool pool(threads);
      std::vector<Scalar> scratch(gemm_scratch_count<Scalar>(c.M, c.N, c.K, threads));
      std::vector<Scalar> C(static_cast<std::size_t>(c.M * c.N)), Cp(C.size());
      gemm<Scalar>(c.M, c.N, c.K, A.data(), lda, c.ta, B.data(), ldb, c.tb, C.data(), c.N, epi,
                   Span<Scalar>(scratch.data(), scratch.size()), &pool);
      gemm<Scalar>(c.M, A.data(), lda, c.ta, packed_b.value(), Cp.data(), c.N, epi,
                   Span<Scalar>(scratch.data(), scratch.size()), &pool);
      if (threads == 1) {
        ref = C;
        ref_packed = Cp;
      } else {
        CHECK(std::memcmp(ref.data(), C.data(), C.size() * sizeof(Scalar)) == 0);
        CHECK(std::memcmp(ref_packed.data(), Cp.data(), Cp.size() * sizeof(Scalar)) == 0);
      }
    }
  }
}

TEST_CASE_TEMPLATE("gemm: an empty reduction (K = 0) leaves only the epilogue", Scalar, float,
                   double) {
  std::vector<Scalar> C = {1, -2, 3, -4, 5, -6};
  const std::vector<Scalar> rb = {10, 20};
  GemmEpilogue<Scalar> epi;
  epi.accumulate = true;
  epi.row_bias = rb.data();
  gemm<Scalar>(2, 3, 0, nullptr, 0, Transpose::no, nullptr, 3, Transpose::no, C.data(), 3, epi,
               Span<Scalar>());
  CHECK(C == std::vector<Scalar>{11, 8, 13, 16, 25, 14});
  epi.accumulate = false;
  gemm<Scalar>(2, 3, 0, nullptr, 0, Transpose::no, nullptr, 3, Transpose::no, C.data(), 3, epi,
               Span<Scalar>());
  CHECK(C == std::vector<Scalar>{10, 10, 10, 20, 20, 20});
}

TEST_CASE("gemm: PackedMatrix rejects a leading dimension smaller than the rows it describes") {
  std::vector<float> W(12);
  auto bad = PackedMatrix<float>::pack_b(W.data(), 4, 3, 2, Transpose::yes);
  CHECK_FALSE(bad.ok());
  CHECK(bad.error().code == ErrorCode::invalid_argument);
}

TEST_CASE_TEMPLATE(
    "gemm: a full tile stored from registers equals an edge tile stored through acc, bit for bit",
    Scalar, float, double) {
  // Reversing A's rows and B's columns moves element (m, n) of an (MR + 1)×(NR + 1) product to
  // (MR - m, NR - n): row 0 and column 0, in full tiles here (stored from registers when
  // K <= KC / 2), land in the edge tiles there (stored by store_tile), and back.
  using B = GemmBlocking<Scalar>;
  std::mt19937 rng(17);
  const Index M = B::MR + 1, N = B::NR + 1;
  for (const Index K : {Index{3}, Index{B::KC / 2}, Index{B::KC + 5}}) {
    CAPTURE(K);
    const auto A = random_vector<Scalar>(static_cast<std::size_t>(M * K), rng);
    const auto Bm = random_vector<Scalar>(static_cast<std::size_t>(K * N), rng);
    const auto C0 = random_vector<Scalar>(static_cast<std::size_t>(M * N), rng);
    const auto rb = random_vector<Scalar>(static_cast<std::size_t>(M), rng);
    const auto cb = random_vector<Scalar>(static_cast<std::size_t>(N), rng);
    std::vector<Scalar> Ar(A.size()), Br(Bm.size()), C0r(C0.size()), rbr(rb.size()), cbr(cb.size());
    for (Index m = 0; m < M; ++m) {
      for (Index k = 0; k < K; ++k)
        Ar[static_cast<std::size_t>((M - 1 - m) * K + k)] = A[static_cast<std::size_t>(m * K + k)];
      rbr[static_cast<std::size_t>(M - 1 - m)] = rb[static_cast<std::size_t>(m)];
      for (Index n = 0; n < N; ++n) {
        C0r[static_cast<std::size_t>((M - 1 - m) * N + (N - 1 - n))] =
            C0[static_cast<std::size_t>(m * N + n)];
      }
    }
    for (Index n = 0; n < N; ++n) {
      for (Index k = 0; k < K; ++k)
        Br[static_cast<std::size_t>(k * N + (N - 1 - n))] = Bm[static_cast<std::size_t>(k * N + n)];
      cbr[static_cast<std::size_t>(N - 1 - n)] = cb[static_cast<std::size_t>(n)];
    }
    std::vector<Scalar> scratch(gemm_scratch_count<Scalar>(M, N, K, 1));
    for (const bool accumulate : {false, true}) {
      CAPTURE(accumulate);
      GemmEpilogue<Scalar> e, er;
      e.accumulate = er.accumulate = accumulate;
      e.row_bias = rb.data();
      e.col_bias = cb.data();
      er.row_bias = rbr.data();
      er.col_bias = cbr.data();
      e.activation = er.activation = GemmActivation::relu;
      auto C = C0, Cr = C0r;
      gemm<Scalar>(M, N, K, A.data(), K, Transpose::no, Bm.data(), N, Transpose::no, C.data(), N, e,
                   Span<Scalar>(scratch.data(), scratch.size()));
      gemm<Scalar>(M, N, K, Ar.data(), K, Transpose::no, Br.data(), N, Transpose::no, Cr.data(), N,
                   er, Span<Scalar>(scratch.data(), scratch.size()));
      int differ = 0;
      for (Index m = 0; m < M; ++m) {
        for (Index n = 0; n < N; ++n) {
          const Scalar a = C[static_cast<std::size_t>(m * N + n)];
          const Scalar b = Cr[static_cast<std::size_t>((M - 1 - m) * N + (N - 1 - n))];
          differ += std::memcmp(&a, &b, sizeof(Scalar)) != 0;
        }
      }
      CHECK(differ == 0);
    }
  }
}
