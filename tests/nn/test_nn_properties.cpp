// SPDX-License-Identifier: MIT
// nn primitives beyond the fixtures: a brute-force convolution oracle over many configurations,
// bitwise thread-count independence, masked/out-of-range inputs, and load-time validation.
#include <doctest/doctest.h>

#include "support/vectors.hpp"

#include <cmath>
#include <cstring>
#include <limits>
#include <random>
#include <vector>

#include "adapt3r/nn/attention.hpp"
#include "adapt3r/nn/conv.hpp"
#include "adapt3r/nn/embedding.hpp"
#include "adapt3r/nn/feature_layout.hpp"
#include "adapt3r/nn/linear.hpp"
#include "adapt3r/nn/norms.hpp"
#include "adapt3r/nn/softmax.hpp"

using namespace adapt3r;
using Index = std::ptrdiff_t;

namespace {
using adapt3r::test::cspan;
using adapt3r::test::span;
template <class Scalar>
std::vector<Scalar> rand_vec(std::size_t n, std::mt19937& rng) {
  return adapt3r::test::random_vector<Scalar>(n, rng);
}

// Direct convolution in long double: the textbook sum over (ci, ky, kx), zero padding.
template <class Scalar>
std::vector<long double> conv_oracle(const std::vector<Scalar>& x, const std::vector<Scalar>& w,
                                     const std::vector<Scalar>& b, const nn::Conv2dOptions& o,
                                     Index H, Index W) {
  const Index Ho = o.out_h(H), Wo = o.out_w(W), cin_g = o.in_channels / o.groups,
              cout_g = o.out_channels / o.groups;
  std::vector<long double> y(static_cast<std::size_t>(o.out_channels * Ho * Wo));
  for (Index co = 0; co < o.out_channels; ++co) {
    const Index g = co / cout_g;
    for (Index oy = 0; oy < Ho; ++oy) {
      for (Index ox = 0; ox < Wo; ++ox) {
        long double s = b.empty() ? 0 : b[static_cast<std::size_t>(co)];
        for (Index ci = 0; ci < cin_g; ++ci) {
          for (Index ky = 0; ky < o.kernel_h; ++ky) {
            for (Index kx = 0; kx < o.kernel_w; ++kx) {
              const Index iy = oy * o.stride_h - o.pad_h + ky * o.dilation_h;
              const Index ix = ox * o.stride_w - o.pad_w + kx * o.dilation_w;
              if (iy < 0 || iy >= H || ix < 0 || ix >= W) continue;
              s += static_cast<long double>(
                       x[static_cast<std::size_t>(((g * cin_g + ci) * H + iy) * W + ix)]) *
                   w[static_cast<std::size_t>(((co * cin_g + ci) * o.kernel_h + ky) * o.kernel_w +
                                              kx)];
            }
          }
        }
        y[static_cast<std::size_t>((co * Ho + oy) * Wo + ox)] = s;
      }
    }
  }
  return y;
}
}  // namespace

TEST_CASE_TEMPLATE("conv2d: matches a direct long-double convolution over random configurations",
                   Scalar, float, double) {
  std::mt19937 rng(2024);
  std::uniform_int_distribution<int> pick(0, 1 << 20);
  for (int trial = 0; trial < 40; ++trial) {
    CAPTURE(trial);
    nn::Conv2dOptions o;
    o.groups = 1 + pick(rng) % 3;
    o.in_channels = o.groups * (1 + pick(rng) % 5);
    o.out_channels = o.groups * (1 + pick(rng) % 7);
    o.kernel_h = 1 + pick(rng) % 3;
    o.kernel_w = 1 + pick(rng) % 3;
    o.stride_h = 1 + pick(rng) % 2;
    o.stride_w = 1 + pick(rng) % 2;
    o.dilation_h = 1 + pick(rng) % 2;
    o.dilation_w = 1 + pick(rng) % 2;
    o.pad_h = pick(rng) % 3;
    o.pad_w = pick(rng) % 3;
    const Index H = 5 + pick(rng) % 30,
                W = 5 + pick(rng) % 70;  // wide rows exercise one-row panels
    const auto x = rand_vec<Scalar>(static_cast<std::size_t>(o.in_channels * H * W), rng);
    const auto w = rand_vec<Scalar>(static_cast<std::size_t>(o.weight_size()), rng);
    const auto b = trial % 2 ? rand_vec<Scalar>(static_cast<std::size_t>(o.out_channels), rng)
                             : std::vector<Scalar>{};
    auto conv = nn::Conv2d<Scalar>::create(cspan(w), cspan(b), o);
    REQUIRE(conv.ok());
    const auto ref = conv_oracle(x, w, b, o, H, W);
    std::vector<Scalar> y(ref.size()), scratch(conv.value().scratch_count(H, W, 1));
    conv.value().forward(x.data(), 1, H, W, y.data(), span(scratch));
    const long double eps = std::numeric_limits<Scalar>::epsilon();
    const long double K =
        static_cast<long double>(o.in_channels / o.groups * o.kernel_h * o.kernel_w);
    for (std::size_t i = 0; i < ref.size(); ++i) {
      if (std::fabs(static_cast<long double>(y[i]) - ref[i]) > 4 * eps * (K + 1)) {
        CAPTURE(i);
        CHECK(static_cast<double>(y[i]) == doctest::Approx(static_cast<double>(ref[i])));
        break;
      }
    }
  }
}

TEST_CASE_TEMPLATE(
    "conv2d: the CLIP stem and layer1 convolutions are bitwise identical on 1-4 threads", Scalar,
    float, double) {
  std::mt19937 rng(5);
  struct Shape {
    Index cin, cout, k, stride, pad, hw;
  };
  // encoder.md §3.2 at reduced resolution: conv1 3->32 s2, conv2 32->32, layer1 1x1 64->256.
  for (const Shape& s :
       {Shape{3, 32, 3, 2, 1, 40}, Shape{32, 32, 3, 1, 1, 20}, Shape{64, 256, 1, 1, 0, 16}}) {
    nn::Conv2dOptions o;
    o.in_channels = s.cin;
    o.out_channels = s.cout;
    o.kernel_h = o.kernel_w = s.k;
    o.stride_h = o.stride_w = s.stride;
    o.pad_h = o.pad_w = s.pad;
    const auto x = rand_vec<Scalar>(static_cast<std::size_t>(s.cin * s.hw * s.hw), rng);
    const auto w = rand_vec<Scalar>(static_cast<std::size_t>(o.weight_size()), rng);
    const auto b = rand_vec<Scalar>(static_cast<std::size_t>(s.cout), rng);
    auto conv = nn::Conv2d<Scalar>::create(cspan(w), cspan(b), o);
    REQUIRE(conv.ok());
    std::vector<Scalar> ref;
    for (int threads = 1; threads <= 4; ++threads) {
      CAPTURE(threads);
      ThreadPool pool(threads);
      std::vector<Scalar> y(static_cast<std::size_t>(s.cout * o.out_h(s.hw) * o.out_w(s.hw)));
      std::vector<Scalar> scratch(conv.value().scratch_count(s.hw, s.hw, threads));
      conv.value().forward(x.data(), 1, s.hw, s.hw, y.data(), span(scratch), &pool,
                           nn::Activation::relu);
      if (threads == 1) {
        ref = y;
      } else {
        CHECK(std::memcmp(ref.data(), y.data(), y.size() * sizeof(Scalar)) == 0);
      }
    }
  }
}

TEST_CASE_TEMPLATE("batchnorm folding: conv + folded BN equals conv followed by the BN formula",
                   Scalar, float, double) {
  std::mt19937 rng(9);
  nn::Conv2dOptions o;
  o.in_channels = 4;
  o.out_channels = 6;
  o.kernel_h = o.kernel_w = 3;
  o.pad_h = o.pad_w = 1;
  const Index H = 7, W = 9;
  const auto x = rand_vec<Scalar>(static_cast<std::size_t>(4 * H * W), rng);
  const auto w = rand_vec<Scalar>(static_cast<std::size_t>(o.weight_size()), rng);
  const auto gamma = rand_vec<Scalar>(6, rng), beta = rand_vec<Scalar>(6, rng),
             mean = rand_vec<Scalar>(6, rng);
  auto var = rand_vec<Scalar>(6, rng);
  for (auto& v : var) v = std::fabs(v) + Scalar(0.1);
  auto folded = nn::Conv2d<Scalar>::create_with_batchnorm(cspan(w), {}, cspan(gamma), cspan(beta),
                                                          cspan(mean), cspan(var), 1e-5, o);
  REQUIRE(folded.ok());
  const auto plain = conv_oracle(x, w, std::vector<Scalar>{}, o, H, W);
  std::vector<Scalar> y(plain.size()), scratch(folded.value().scratch_count(H, W, 1));
  folded.value().forward(x.data(), 1, H, W, y.data(), span(scratch));
  const double tol = std::is_same_v<Scalar, float> ? 2e-5 : 1e-12;
  for (Index c = 0; c < 6; ++c) {
    const long double a =
        gamma[static_cast<std::size_t>(c)] /
        std::sqrt(static_cast<long double>(var[static_cast<std::size_t>(c)]) + 1e-5L);
    for (Index i = 0; i < H * W; ++i) {
      const auto k = static_cast<std::size_t>(c * H * W + i);
      const long double want =
          (plain[k] - mean[static_cast<std::size_t>(c)]) * a + beta[static_cast<std::size_t>(c)];
      CHECK(std::fabs(static_cast<long double>(y[k]) - want) <= tol * (1 + std::fabs(want)));
    }
  }
}

TEST_CASE_TEMPLATE(
    "batchnorm folding refuses a negative variance and a fold that overflows, naming the channel",
    Scalar, float, double) {
  nn::Conv2dOptions o;
  o.in_channels = 1;
  o.out_channels = 2;
  o.kernel_h = o.kernel_w = 1;
  const std::vector<Scalar> w = {1, 1}, beta = {0, 0}, mean = {0, 0};
  const std::vector<Scalar> gamma = {1, 1}, var = {1, -0.5};
  auto neg = nn::Conv2d<Scalar>::create_with_batchnorm(cspan(w), {}, cspan(gamma), cspan(beta),
                                                       cspan(mean), cspan(var), 1e-5, o);
  REQUIRE_FALSE(neg.ok());
  CHECK(neg.error().message == "nn::fold_batchnorm: running_var[1] = -0.5 is negative");
  // γ / √(0 + 1e-5) = 316·γ: the largest finite γ folds past the scalar's range.
  const std::vector<Scalar> huge = {std::numeric_limits<Scalar>::max(), 1}, zero_var = {0, 1};
  auto over = nn::Conv2d<Scalar>::create_with_batchnorm(cspan(w), {}, cspan(huge), cspan(beta),
                                                        cspan(mean), cspan(zero_var), 1e-5, o);
  REQUIRE_FALSE(over.ok());
  CHECK(over.error().message.find("nn::fold_batchnorm: channel 0 (gamma = ") == 0);
  CHECK(over.error().message.find("folds to a value beyond the range of the scalar type") !=
        std::string::npos);
}

namespace {
// One compiled copy for every call, as ConditionalUnet1D::norm_groups runs it: under FMA
// contraction two inlined copies of the same source may round differently.
template <class Scalar, class Post>
ADAPT3R_NOINLINE void groups_once(const nn::GroupNorm<Scalar>& gn, Scalar* v, Index T, Index g0,
                                  Index g1, const Post& post) {
  gn.forward_groups(v, T, v, g0, g1, post);
}
}  // namespace

TEST_CASE_TEMPLATE(
    "group_norm: any split of the groups gives the whole call's bits, and post sees each group "
    "once, in order, right after its norm",
    Scalar, float, double) {
  std::mt19937 rng(19);
  for (const Index groups : {1, 2, 3, 8, 9, 20}) {
    CAPTURE(groups);
    const Index cg = 1 + static_cast<Index>(rng() % 4), C = groups * cg,
                T = 1 + static_cast<Index>(rng() % 9);
    const auto x = rand_vec<Scalar>(static_cast<std::size_t>(C * T), rng);
    const auto gamma = rand_vec<Scalar>(static_cast<std::size_t>(C), rng);
    const auto beta = rand_vec<Scalar>(static_cast<std::size_t>(C), rng);
    auto gn = nn::GroupNorm<Scalar>::create(groups, C, cspan(gamma), cspan(beta));
    REQUIRE(gn.ok());
    // post doubles each group's values and records them; what it saw is kept to compare.
    std::vector<Scalar> y, saw(x.size());
    std::vector<Index> order;
    const auto post = [&](Index c0, Index c1, Scalar* v) {
      CHECK(v == y.data() + c0 * T);
      CHECK(c1 - c0 == cg);
      order.push_back(c0);
      for (Index i = 0; i < (c1 - c0) * T; ++i) {
        saw[static_cast<std::size_t>(c0 * T + i)] = v[i];
        v[i] *= 2;
      }
    };
    y = x;
    groups_once(gn.value(), y.data(), T, 0, groups, post);
    const std::vector<Scalar> whole = y, whole_saw = saw;
    REQUIRE(order.size() == static_cast<std::size_t>(groups));
    for (Index g = 0; g < groups; ++g) CHECK(order[static_cast<std::size_t>(g)] == g * cg);
    for (std::size_t i = 0; i < y.size(); ++i) CHECK(whole[i] == 2 * whole_saw[i]);
    // The norm itself: the formula with a two-pass mean and biased variance per group.
    for (Index g = 0; g < groups; ++g) {
      long double mean = 0, var = 0;
      const auto n = static_cast<std::size_t>(cg * T), off = static_cast<std::size_t>(g) * n;
      for (std::size_t i = 0; i < n; ++i) mean += x[off + i];
      mean /= static_cast<long double>(n);
      for (std::size_t i = 0; i < n; ++i) var += (x[off + i] - mean) * (x[off + i] - mean);
      var /= static_cast<long double>(n);
      for (std::size_t i = 0; i < n; ++i) {
        const std::size_t c = off / static_cast<std::size_t>(T) + i / static_cast<std::size_t>(T);
        const long double want = (x[off + i] - mean) / std::sqrt(var + 1e-5L) * gamma[c] + beta[c];
        CHECK(std::fabs(static_cast<long double>(whole_saw[off + i]) - want) <=
              64 * std::numeric_limits<Scalar>::epsilon() * (1 + std::fabs(want)));
      }
    }
    // Split at each point: the same bits.
    for (Index cut = 0; cut <= groups; ++cut) {
      y = x;
      order.clear();
      groups_once(gn.value(), y.data(), T, 0, cut, post);
      groups_once(gn.value(), y.data(), T, cut, groups, post);
      CHECK(std::memcmp(y.data(), whole.data(), y.size() * sizeof(Scalar)) == 0);
      CHECK(std::memcmp(saw.data(), whole_saw.data(), y.size() * sizeof(Scalar)) == 0);
      CHECK(order.size() == static_cast<std::size_t>(groups));
    }
  }
}

TEST_CASE_TEMPLATE(
    "attention: a query with every key masked gives zeros and Status::fully_masked, never NaN",
    Scalar, float, double) {
  std::mt19937 rng(3);
  const Index E = 16, H = 2, L = 3, S = 4;
  const auto w_in = rand_vec<Scalar>(3 * E * E, rng), b_in = rand_vec<Scalar>(3 * E, rng);
  const auto w_out = rand_vec<Scalar>(E * E, rng), b_out = rand_vec<Scalar>(E, rng);
  auto mha = nn::MultiheadAttention<Scalar>::create(cspan(w_in), cspan(b_in), cspan(w_out),
                                                    cspan(b_out), E, H);
  REQUIRE(mha.ok());
  const auto q = rand_vec<Scalar>(L * E, rng), kv = rand_vec<Scalar>(S * E, rng);
  bool attn[L * S] = {};
  for (Index s = 0; s < S; ++s) attn[1 * S + s] = true;  // query 1 may attend nothing
  nn::AttentionMasks masks;
  masks.attn = attn;
  std::vector<Scalar> y(L * E), scratch(mha.value().scratch_count(L, S, 1));
  CHECK(mha.value().forward(q.data(), L, kv.data(), kv.data(), S, y.data(), masks, span(scratch)) ==
        Status::fully_masked);
  for (const Scalar v : y) CHECK(std::isfinite(v));
  // Its attention output is zero, so its row is out_proj's bias.
  for (Index e = 0; e < E; ++e)
    CHECK(y[static_cast<std::size_t>(E + e)] == b_out[static_cast<std::size_t>(e)]);
}

TEST_CASE_TEMPLATE("softmax: shift invariance, an empty row, and in-place use", Scalar, float,
                   double) {
  std::vector<Scalar> x = {1, 2, 3, 4}, y(4), z = {1001, 1002, 1003, 1004};
  CHECK(nn::softmax(cspan(x), span(y)) == Status::ok);
  CHECK(nn::softmax(cspan(z), span(z)) == Status::ok);
  for (std::size_t i = 0; i < 4; ++i)
    CHECK(static_cast<double>(y[i]) == doctest::Approx(static_cast<double>(z[i])));
  CHECK(nn::softmax(Span<const Scalar>(), Span<Scalar>()) == Status::ok);
}

TEST_CASE_TEMPLATE("embedding: an out-of-range index gives a zero row and index_out_of_range",
                   Scalar, float, double) {
  const std::vector<Scalar> table = {1, 2, 3, 4, 5, 6};
  auto e = nn::Embedding<Scalar>::create(cspan(table), 3, 2);
  REQUIRE(e.ok());
  const std::vector<std::int64_t> idx = {2, 3, -1, 0};
  std::vector<Scalar> y(8, Scalar(7));
  CHECK(e.value().forward(cspan(idx), span(y)) == Status::index_out_of_range);
  CHECK(y == std::vector<Scalar>{5, 6, 0, 0, 0, 0, 1, 2});
}

TEST_CASE("nn: loading rejects inconsistent shapes with a message naming them") {
  const std::vector<float> w(12), b(5);
  auto lin = nn::Linear<float>::create(cspan(w), cspan(b), 3, 4);
  REQUIRE_FALSE(lin.ok());
  CHECK(lin.error().code == ErrorCode::shape_mismatch);
  auto gn = nn::GroupNorm<float>::create(3, 8, {}, {});
  REQUIRE_FALSE(gn.ok());
  CHECK(gn.error().code == ErrorCode::invalid_config);
  auto mha = nn::MultiheadAttention<float>::create(cspan(w), {}, cspan(w), {}, 6, 4);
  REQUIRE_FALSE(mha.ok());
  nn::Conv2dOptions o;
  o.in_channels = 3;
  o.out_channels = 2;
  o.groups = 2;
  CHECK_FALSE(nn::Conv2d<float>::create(cspan(w), {}, o).ok());
}

TEST_CASE_TEMPLATE(
    "conv_transpose1d: matches the scatter definition for random kernel/stride/padding", Scalar,
    float, double) {
  std::mt19937 rng(77);
  std::uniform_int_distribution<int> pick(0, 1 << 20);
  for (int trial = 0; trial < 20; ++trial) {
    CAPTURE(trial);
    nn::ConvTranspose1dOptions o;
    o.in_channels = 1 + pick(rng) % 6;
    o.out_channels = 1 + pick(rng) % 6;
    o.kernel = 1 + pick(rng) % 5;
    o.stride = 1 + pick(rng) % 3;
    o.padding = pick(rng) % o.kernel;
    o.output_padding = pick(rng) % o.stride;
    const Index T = 1 + pick(rng) % 9;
    if (o.out_length(T) <= 0) continue;
    const auto x = rand_vec<Scalar>(static_cast<std::size_t>(o.in_channels * T), rng);
    const auto w =
        rand_vec<Scalar>(static_cast<std::size_t>(o.in_channels * o.out_channels * o.kernel), rng);
    const auto b = rand_vec<Scalar>(static_cast<std::size_t>(o.out_channels), rng);
    auto conv = nn::ConvTranspose1d<Scalar>::create(cspan(w), cspan(b), o);
    REQUIRE(conv.ok());
    const Index To = o.out_length(T);
    std::vector<long double> ref(static_cast<std::size_t>(o.out_channels * To));
    for (Index oc = 0; oc < o.out_channels; ++oc) {
      for (Index t = 0; t < To; ++t)
        ref[static_cast<std::size_t>(oc * To + t)] = b[static_cast<std::size_t>(oc)];
    }
    for (Index i = 0; i < o.in_channels; ++i) {
      for (Index oc = 0; oc < o.out_channels; ++oc) {
        for (Index k = 0; k < o.kernel; ++k) {
          for (Index t = 0; t < T; ++t) {
            const Index to = t * o.stride + k - o.padding;
            if (to < 0 || to >= To) continue;
            ref[static_cast<std::size_t>(oc * To + to)] +=
                static_cast<long double>(
                    w[static_cast<std::size_t>((i * o.out_channels + oc) * o.kernel + k)]) *
                x[static_cast<std::size_t>(i * T + t)];
          }
        }
      }
    }
    std::vector<Scalar> y(ref.size()), scratch(conv.value().scratch_count(T, 1));
    conv.value().forward(x.data(), 1, T, y.data(), span(scratch));
    const long double tol = 8.0L * std::numeric_limits<Scalar>::epsilon() *
                            static_cast<long double>(o.in_channels * o.kernel + 1);
    for (std::size_t i = 0; i < ref.size(); ++i)
      CHECK(std::fabs(static_cast<long double>(y[i]) - ref[i]) <= tol);
  }
}

TEST_CASE_TEMPLATE(
    "linear: strided input rows, accumulate and a second-pass activation follow the formula",
    Scalar, float, double) {
  std::mt19937 rng(31);
  const Index in = 37, out = 45, rows = 11, ldx = in + 5;
  const auto x = rand_vec<Scalar>(static_cast<std::size_t>(rows * ldx), rng);
  const auto w = rand_vec<Scalar>(static_cast<std::size_t>(out * in), rng);
  const auto b = rand_vec<Scalar>(static_cast<std::size_t>(out), rng);
  const auto y0 = rand_vec<Scalar>(static_cast<std::size_t>(rows * out), rng);
  auto lin = nn::Linear<Scalar>::create(cspan(w), cspan(b), in, out);
  REQUIRE(lin.ok());
  ThreadPool pool(2);
  std::vector<Scalar> y = y0, scratch(lin.value().scratch_count(rows, 2));
  lin.value().forward(x.data(), rows, y.data(), span(scratch), &pool, nn::Activation::gelu_tanh,
                      true, ldx);
  for (Index r = 0; r < rows; ++r) {
    for (Index o = 0; o < out; ++o) {
      long double s = y0[static_cast<std::size_t>(r * out + o)] +
                      static_cast<long double>(b[static_cast<std::size_t>(o)]);
      for (Index i = 0; i < in; ++i) {
        s += static_cast<long double>(x[static_cast<std::size_t>(r * ldx + i)]) *
             w[static_cast<std::size_t>(o * in + i)];
      }
      const double want = static_cast<double>(nn::gelu_tanh(static_cast<long double>(s)));
      CHECK(static_cast<double>(y[static_cast<std::size_t>(r * out + o)]) ==
            doctest::Approx(want).epsilon(std::is_same_v<Scalar, float> ? 1e-5 : 1e-12));
    }
  }
}

TEST_CASE_TEMPLATE("conv1d: dilation and groups map onto the 2-D convolution as PyTorch's Conv1d",
                   Scalar, float, double) {
  std::mt19937 rng(41);
  nn::Conv1dOptions o;
  o.in_channels = 6;
  o.out_channels = 9;
  o.kernel = 3;
  o.stride = 2;
  o.padding = 2;
  o.dilation = 2;
  o.groups = 3;
  const Index T = 13;
  const auto x = rand_vec<Scalar>(static_cast<std::size_t>(6 * T), rng);
  const auto w = rand_vec<Scalar>(static_cast<std::size_t>(9 * 2 * 3), rng);
  const auto b = rand_vec<Scalar>(9, rng);
  auto conv = nn::Conv1d<Scalar>::create(cspan(w), cspan(b), o);
  REQUIRE(conv.ok());
  const Index To = o.out_length(T);
  std::vector<Scalar> y(static_cast<std::size_t>(9 * To)),
      scratch(conv.value().scratch_count(T, 1));
  conv.value().forward(x.data(), 1, T, y.data(), span(scratch));
  for (Index oc = 0; oc < 9; ++oc) {
    const Index g = oc / 3;
    for (Index t = 0; t < To; ++t) {
      long double s = b[static_cast<std::size_t>(oc)];
      for (Index ci = 0; ci < 2; ++ci) {
        for (Index k = 0; k < 3; ++k) {
          const Index ti = t * 2 - 2 + k * 2;
          if (ti < 0 || ti >= T) continue;
          s += static_cast<long double>(w[static_cast<std::size_t>((oc * 2 + ci) * 3 + k)]) *
               x[static_cast<std::size_t>((g * 2 + ci) * T + ti)];
        }
      }
      CHECK(static_cast<double>(y[static_cast<std::size_t>(oc * To + t)]) ==
            doctest::Approx(static_cast<double>(s))
                .epsilon(std::is_same_v<Scalar, float> ? 1e-5 : 1e-12));
    }
  }
}

TEST_CASE_TEMPLATE("conv2d: a batch of two images equals two single-image calls, bit for bit",
                   Scalar, float, double) {
  std::mt19937 rng(53);
  nn::Conv2dOptions o;
  o.in_channels = 4;
  o.out_channels = 10;
  o.kernel_h = o.kernel_w = 3;
  o.pad_h = o.pad_w = 1;
  o.groups = 2;
  const Index H = 9, W = 40;
  const auto x = rand_vec<Scalar>(static_cast<std::size_t>(2 * 4 * H * W), rng);
  const auto w = rand_vec<Scalar>(static_cast<std::size_t>(o.weight_size()), rng);
  const auto b = rand_vec<Scalar>(10, rng);
  auto conv = nn::Conv2d<Scalar>::create(cspan(w), cspan(b), o);
  REQUIRE(conv.ok());
  const std::size_t per = static_cast<std::size_t>(10 * H * W);
  std::vector<Scalar> both(2 * per), one(2 * per), scratch(conv.value().scratch_count(H, W, 1));
  conv.value().forward(x.data(), 2, H, W, both.data(), span(scratch), nullptr,
                       nn::Activation::silu);
  for (std::size_t i = 0; i < 2; ++i) {
    conv.value().forward(x.data() + i * 4 * H * W, 1, H, W, one.data() + i * per, span(scratch),
                         nullptr, nn::Activation::silu);
  }
  CHECK(std::memcmp(both.data(), one.data(), both.size() * sizeof(Scalar)) == 0);
}

TEST_CASE_TEMPLATE(
    "conv2d: patches read in place from phase planes give the bits of packed im2col patches",
    Scalar, float, double) {
  // The packed reference: the [K, N] patch matrix written out, then the same GEMM (the weights
  // packed as Conv2d packs them, the same epilogue) per group.
  const Index NR = GemmBlocking<Scalar>::NR;
  std::mt19937 rng(61);
  std::uniform_int_distribution<int> pick(0, 1 << 20);
  int in_place_cases = 0, multi_block_cases = 0;
  for (int trial = 0; trial < 24; ++trial) {
    CAPTURE(trial);
    nn::Conv2dOptions o;
    o.groups = 1 + pick(rng) % 2;
    // Every third trial has enough channels for a reduction of several K blocks, some past the
    // longest one run tile by tile (kTileOrderMaxK).
    o.in_channels = o.groups * (trial % 3 == 1 ? 30 + pick(rng) % 90 : 1 + pick(rng) % 4);
    o.out_channels = o.groups * (1 + pick(rng) % 9);
    o.kernel_h = 1 + pick(rng) % 3;
    o.kernel_w = trial % 4 == 3 ? 1 : 2 + pick(rng) % 2;  // kw = 1: panels span output rows
    o.stride_h = 1 + pick(rng) % 3;
    o.stride_w = 1 + pick(rng) % 3;
    o.dilation_h = 1 + pick(rng) % 2;
    o.dilation_w = 1 + pick(rng) % 2;
    o.pad_h = pick(rng) % 3;
    o.pad_w = pick(rng) % 3;
    // Pick the output size, then an input size that gives it.
    const Index Ho = 1 + pick(rng) % 6;
    const Index Wo = o.kernel_w == 1 && trial % 8 == 3 ? NR / 2 : NR * (1 + pick(rng) % 2);
    const Index H = std::max<Index>(1, (Ho - 1) * o.stride_h + 1 + o.dilation_h * (o.kernel_h - 1) -
                                           2 * o.pad_h) +
                    pick(rng) % o.stride_h;
    const Index W = std::max<Index>(1, (Wo - 1) * o.stride_w + 1 + o.dilation_w * (o.kernel_w - 1) -
                                           2 * o.pad_w) +
                    pick(rng) % o.stride_w;
    if (o.out_h(H) < 1 || o.out_w(W) < 1) continue;
    const auto x = rand_vec<Scalar>(static_cast<std::size_t>(o.in_channels * H * W), rng);
    const auto w = rand_vec<Scalar>(static_cast<std::size_t>(o.weight_size()), rng);
    const auto b = rand_vec<Scalar>(static_cast<std::size_t>(o.out_channels), rng);
    auto conv = nn::Conv2d<Scalar>::create(cspan(w), cspan(b), o);
    REQUIRE(conv.ok());
    const bool in_place = conv.value().reads_patches_in_place(H, W);
    in_place_cases += in_place;
    const Index ho = o.out_h(H), wo = o.out_w(W), N = ho * wo, cin_g = o.in_channels / o.groups,
                cout_g = o.out_channels / o.groups, K = cin_g * o.kernel_h * o.kernel_w;
    multi_block_cases += in_place && K > GemmBlocking<Scalar>::KC;
    const auto y0 = rand_vec<Scalar>(static_cast<std::size_t>(o.out_channels * N), rng);
    for (const bool accumulate : {false, true}) {
      CAPTURE(accumulate);
      std::vector<Scalar> ref = y0, cols(static_cast<std::size_t>(K * N));
      std::vector<Scalar> gs(gemm_scratch_count<Scalar>(cout_g, N, K, 1, true, false));
      for (Index gi = 0; gi < o.groups; ++gi) {
        for (Index k = 0; k < K; ++k) {
          const Index c = k / (o.kernel_h * o.kernel_w), ky = k / o.kernel_w % o.kernel_h,
                      kx = k % o.kernel_w;
          for (Index n = 0; n < N; ++n) {
            const Index iy = n / wo * o.stride_h - o.pad_h + ky * o.dilation_h;
            const Index ix = n % wo * o.stride_w - o.pad_w + kx * o.dilation_w;
            cols[static_cast<std::size_t>(k * N + n)] =
                iy >= 0 && iy < H && ix >= 0 && ix < W
                    ? x[static_cast<std::size_t>(((gi * cin_g + c) * H + iy) * W + ix)]
                    : Scalar(0);
          }
        }
        auto a =
            PackedMatrix<Scalar>::pack_a(w.data() + gi * cout_g * K, cout_g, K, K, Transpose::no);
        REQUIRE(a.ok());
        GemmEpilogue<Scalar> epi;
        epi.accumulate = accumulate;
        epi.row_bias = b.data() + gi * cout_g;
        epi.activation = GemmActivation::relu;
        gemm<Scalar>(a.value(), N, cols.data(), N, Transpose::no, ref.data() + gi * cout_g * N, N,
                     epi, span(gs));
      }
      for (int threads : {1, 3}) {
        CAPTURE(threads);
        ThreadPool pool(threads);
        std::vector<Scalar> y = y0, scratch(conv.value().scratch_count(H, W, threads));
        conv.value().forward(x.data(), 1, H, W, y.data(), span(scratch), &pool,
                             nn::Activation::relu, accumulate);
        CHECK(std::memcmp(ref.data(), y.data(), y.size() * sizeof(Scalar)) == 0);
      }
    }
  }
  // Most configurations take the in-place path (the others: 1×1 kernels), some of them with
  // several K blocks per tile.
  CHECK(in_place_cases >= 12);
  CHECK(multi_block_cases >= 3);
  MESSAGE("in place: ", in_place_cases, ", of which several K blocks: ", multi_block_cases);
}

namespace {
// A batch of [C, H, W] planes in another layout, and back (`back`), with the index maps written
// out here: panels of width P put (c, n) at (n / P)·C·P + c·P + n % P, padded puts (c, y, x) at
// c·(H + 2)·(W + 2) + (y + 1)·(W + 2) + x + 1 (a border of `fill`, which `back` checks is 0).
template <class Scalar>
std::vector<Scalar> relayout(const std::vector<Scalar>& x, nn::FeatureLayout layout, Index batch,
                             Index C, Index H, Index W, bool back = false,
                             Scalar fill = Scalar(0)) {
  const Index P = GemmBlocking<Scalar>::NR, N = H * W;
  const Index image = layout == nn::FeatureLayout::padded ? C * (H + 2) * (W + 2) : C * N;
  std::vector<Scalar> y(static_cast<std::size_t>(back ? batch * C * N : batch * image), fill);
  if (back && layout == nn::FeatureLayout::padded) {
    Index border_nonzero = 0;
    for (Index b = 0; b < batch; ++b) {
      for (Index c = 0; c < C; ++c) {
        for (Index r = 0; r < H + 2; ++r) {
          for (Index q = 0; q < W + 2; ++q) {
            const bool border = r == 0 || r == H + 1 || q == 0 || q == W + 1;
            border_nonzero +=
                border &&
                x[static_cast<std::size_t>(b * image + (c * (H + 2) + r) * (W + 2) + q)] !=
                    Scalar(0);
          }
        }
      }
    }
    CHECK(border_nonzero == 0);
  }
  for (Index b = 0; b < batch; ++b) {
    for (Index c = 0; c < C; ++c) {
      for (Index n = 0; n < N; ++n) {
        Index at = b * C * N + c * N + n;
        if (layout == nn::FeatureLayout::panels) at = b * image + n / P * C * P + c * P + n % P;
        if (layout == nn::FeatureLayout::padded)
          at = b * image + (c * (H + 2) + n / W + 1) * (W + 2) + n % W + 1;
        const auto planes = static_cast<std::size_t>(b * C * N + c * N + n);
        if (back) {
          y[planes] = x[static_cast<std::size_t>(at)];
        } else {
          y[static_cast<std::size_t>(at)] = x[planes];
        }
      }
    }
  }
  return y;
}
}  // namespace

TEST_CASE_TEMPLATE(
    "conv2d: inputs and outputs as panels or padded give the bits of planes, borders zero", Scalar,
    float, double) {
  using nn::FeatureLayout;
  const Index P = GemmBlocking<Scalar>::NR, KC = GemmBlocking<Scalar>::KC;
  std::mt19937 rng(67);
  std::uniform_int_distribution<int> pick(0, 1 << 20);
  int panel_inputs = 0, padded_inputs = 0, padded_outputs = 0;
  for (int trial = 0; trial < 16; ++trial) {
    CAPTURE(trial);
    nn::Conv2dOptions o;
    // Even trials: 1×1 convolutions (panels in), up to exactly KC input channels; odd trials:
    // 3×3 pad 1 (padded in) and 2×2 stride 2 (packed patches). Every output is written in every
    // layout that fits it.
    const bool pointwise = trial % 2 == 0, strided = trial % 4 == 3;
    o.in_channels =
        trial % 4 == 0 ? KC - pick(rng) % 2 * (1 + pick(rng) % 200) : 1 + pick(rng) % 40;
    o.out_channels = 1 + pick(rng) % 70;
    if (!pointwise) {
      o.kernel_h = o.kernel_w = strided ? 2 : 3;
      o.stride_h = o.stride_w = strided ? 2 : 1;
      o.pad_h = o.pad_w = strided ? 0 : 1;
    }
    // An output of a whole number of panels: Wo = P (padded fits) or P/2, Ho even.
    const Index Wo = pick(rng) % 2 ? P : P / 2, Ho = 2 * (1 + pick(rng) % 3);
    const Index H = Ho * o.stride_h, W = Wo * o.stride_w, batch = 1 + trial % 3 / 2;
    const auto x = rand_vec<Scalar>(static_cast<std::size_t>(batch * o.in_channels * H * W), rng);
    const auto w = rand_vec<Scalar>(static_cast<std::size_t>(o.weight_size()), rng);
    const auto b = rand_vec<Scalar>(static_cast<std::size_t>(o.out_channels), rng);
    auto made = nn::Conv2d<Scalar>::create(cspan(w), cspan(b), o);
    REQUIRE(made.ok());
    const nn::Conv2d<Scalar>& conv = made.value();
    REQUIRE(conv.writes_panels(H, W));
    CHECK(conv.accepts_panels(H, W) == pointwise);
    CHECK(conv.accepts_padded(H, W) ==
          (!pointwise && !strided && conv.reads_patches_in_place(H, W)));
    CHECK(conv.writes_padded(H, W) == (Wo == P));
    const auto y0 =
        rand_vec<Scalar>(static_cast<std::size_t>(batch * o.out_channels * Ho * Wo), rng);
    for (const bool accumulate : {false, true}) {
      CAPTURE(accumulate);
      std::vector<Scalar> ref = y0, scratch(conv.scratch_count(H, W, 3));
      conv.forward(x.data(), batch, H, W, ref.data(), span(scratch), nullptr, nn::Activation::relu,
                   accumulate);
      for (const FeatureLayout in :
           {FeatureLayout::planes, FeatureLayout::panels, FeatureLayout::padded}) {
        if (in == FeatureLayout::panels && !conv.accepts_panels(H, W)) continue;
        if (in == FeatureLayout::padded && !conv.accepts_padded(H, W)) continue;
        for (const FeatureLayout out :
             {FeatureLayout::planes, FeatureLayout::panels, FeatureLayout::padded}) {
          if (out == FeatureLayout::padded && !conv.writes_padded(H, W)) continue;
          panel_inputs += in == FeatureLayout::panels && !accumulate;
          padded_inputs += in == FeatureLayout::padded && !accumulate;
          padded_outputs += out == FeatureLayout::padded && !accumulate;
          for (int threads : {1, 3}) {
            CAPTURE(static_cast<int>(in));
            CAPTURE(static_cast<int>(out));
            CAPTURE(threads);
            ThreadPool pool(threads);
            // A border that is not zero (NaN) must come out zero: forward writes it.
            const auto xi = relayout(x, in, batch, o.in_channels, H, W);
            auto y = relayout(y0, out, batch, o.out_channels, Ho, Wo, false,
                              std::numeric_limits<Scalar>::quiet_NaN());
            conv.forward(xi.data(), batch, H, W, y.data(), span(scratch), &pool,
                         nn::Activation::relu, accumulate, in, out);
            y = relayout(y, out, batch, o.out_channels, Ho, Wo, /*back=*/true);
            CHECK(std::memcmp(ref.data(), y.data(), y.size() * sizeof(Scalar)) == 0);
          }
        }
      }
    }
  }
  CHECK(panel_inputs >= 8 * 2);
  CHECK(padded_inputs >= 2);
  CHECK(padded_outputs >= 4);
  MESSAGE("panels in: ", panel_inputs, ", padded in: ", padded_inputs,
          ", padded out: ", padded_outputs);
}

TEST_CASE_TEMPLATE("conv2d: panels are offered only where their layout holds", Scalar, float,
                   double) {
  const Index P = GemmBlocking<Scalar>::NR, KC = GemmBlocking<Scalar>::KC;
  const auto make = [](Index in, Index out, Index k, Index groups) {
    nn::Conv2dOptions o;
    o.in_channels = in;
    o.out_channels = out;
    o.kernel_h = o.kernel_w = k;
    o.pad_h = o.pad_w = k / 2;
    o.groups = groups;
    const std::vector<Scalar> w(static_cast<std::size_t>(o.weight_size()), Scalar(0));
    auto c = nn::Conv2d<Scalar>::create(cspan(w), {}, o);
    REQUIRE(c.ok());
    return std::move(c).value();
  };
  CHECK(make(KC, 8, 1, 1).accepts_panels(2, P));
  CHECK_FALSE(make(KC + 1, 8, 1, 1).accepts_panels(2, P));  // more than one K block
  CHECK_FALSE(make(8, 8, 3, 1).accepts_panels(2, P));       // patches, not a plain matrix
  CHECK_FALSE(make(8, 8, 1, 2).accepts_panels(2, P));       // groups interleave channels
  CHECK_FALSE(make(8, 8, 1, 1).accepts_panels(3, P / 2 + 1));
  CHECK(make(8, 8, 3, 1).writes_panels(2, P));
  CHECK_FALSE(make(8, 8, 3, 1).writes_panels(1, P / 2));
  CHECK_FALSE(make(8, 8, 3, 2).writes_panels(2, P));
  CHECK(make(8, 8, 3, 1).accepts_padded(2, P));
  CHECK_FALSE(make(8, 8, 1, 1).accepts_padded(2, P));  // pad 0: its planes are the image itself
  CHECK_FALSE(make(8, 8, 5, 1).accepts_padded(4, P));  // pad 2
  CHECK_FALSE(make(8, 8, 3, 2).accepts_padded(2, P));
  CHECK(make(8, 8, 1, 1).writes_padded(3, 2 * P));
  CHECK_FALSE(make(8, 8, 1, 1).writes_padded(2 * P, P / 2));  // rows are not whole panels
  CHECK_FALSE(make(8, 8, 1, 2).writes_padded(2, P));
  // Between two layers: panels where both can, else padded where both can, else planes.
  using nn::FeatureLayout;
  CHECK(nn::handover_layout(make(8, 8, 3, 1), 2, P, make(8, 8, 1, 1)) == FeatureLayout::panels);
  CHECK(nn::handover_layout(make(8, 8, 1, 1), 2, P, make(8, 8, 3, 1)) == FeatureLayout::padded);
  CHECK(nn::handover_layout(make(8, 8, 1, 1), 4, P / 2, make(8, 8, 3, 1)) == FeatureLayout::planes);
  CHECK(nn::handover_layout(make(8, 8, 1, 1), 3, P / 2 + 1, make(8, 8, 1, 1)) ==
        FeatureLayout::planes);
}
