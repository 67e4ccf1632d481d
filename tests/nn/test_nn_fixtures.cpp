// SPDX-License-Identifier: MIT
// Every nn primitive against PyTorch fixtures (tools/fixtures/gen_fixtures.py), float32 and
// float64.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <utility>
#include <vector>

#include "adapt3r/compute/thread_pool.hpp"
#include "adapt3r/nn/activations.hpp"
#include "adapt3r/nn/attention.hpp"
#include "adapt3r/nn/conv.hpp"
#include "adapt3r/nn/embedding.hpp"
#include "adapt3r/nn/linear.hpp"
#include "adapt3r/nn/norms.hpp"
#include "adapt3r/nn/pooling.hpp"
#include "adapt3r/nn/softmax.hpp"
#include "fixture.hpp"
#include "support/vectors.hpp"

using namespace adapt3r;
using fixture::as;
using fixture::check_close;
using fixture::check_exact;
using fixture::out_name;

using adapt3r::test::cspan;
using adapt3r::test::span;

TEST_CASE_TEMPLATE("nn fixtures: Linear matches torch.nn.Linear", Scalar, float, double) {
  fixture::File f("nn/linear.safetensors");
  const auto x = as<Scalar>(f.get<float>("x"));
  const auto w = as<Scalar>(f.get<float>("weight"));
  const auto b = as<Scalar>(f.get<float>("bias"));
  const auto ref = f.get<Scalar>(out_name<Scalar>("y"));
  const auto shp = f.shape("weight");
  const auto out = static_cast<std::ptrdiff_t>(shp[0]), in = static_cast<std::ptrdiff_t>(shp[1]);
  const auto rows = static_cast<std::ptrdiff_t>(x.size()) / in;
  auto lin = nn::Linear<Scalar>::create(cspan(w), cspan(b), in, out);
  REQUIRE(lin.ok());
  for (int threads : {1, 2}) {
    ThreadPool pool(threads);
    std::vector<Scalar> y(ref.size()), scratch(lin.value().scratch_count(rows, threads));
    lin.value().forward(x.data(), rows, y.data(), span(scratch), &pool);
    check_close("Linear", y.data(), ref);
  }
}

TEST_CASE_TEMPLATE("nn fixtures: LayerNorm matches torch.nn.LayerNorm", Scalar, float, double) {
  fixture::File f("nn/layer_norm.safetensors");
  const auto x = as<Scalar>(f.get<float>("x"));
  const auto g = as<Scalar>(f.get<float>("weight"));
  const auto b = as<Scalar>(f.get<float>("bias"));
  const auto ref = f.get<Scalar>(out_name<Scalar>("y"));
  auto ln =
      nn::LayerNorm<Scalar>::create(static_cast<std::ptrdiff_t>(g.size()), cspan(g), cspan(b));
  REQUIRE(ln.ok());
  std::vector<Scalar> y(x.size());
  ln.value().forward(x.data(), static_cast<std::ptrdiff_t>(x.size() / g.size()), y.data());
  check_close("LayerNorm", y.data(), ref);
}

TEST_CASE_TEMPLATE("nn fixtures: GroupNorm matches torch.nn.GroupNorm(8, 32)", Scalar, float,
                   double) {
  fixture::File f("nn/group_norm.safetensors");
  const auto x = as<Scalar>(f.get<float>("x"));
  const auto g = as<Scalar>(f.get<float>("weight"));
  const auto b = as<Scalar>(f.get<float>("bias"));
  const auto ref = f.get<Scalar>(out_name<Scalar>("y"));
  const auto shp = f.shape("x");
  auto gn =
      nn::GroupNorm<Scalar>::create(8, static_cast<std::ptrdiff_t>(shp[1]), cspan(g), cspan(b));
  REQUIRE(gn.ok());
  std::vector<Scalar> y(x.size());
  gn.value().forward(x.data(), static_cast<std::ptrdiff_t>(shp[0]),
                     static_cast<std::ptrdiff_t>(shp[2]), y.data());
  check_close("GroupNorm", y.data(), ref);
}

namespace {
std::ptrdiff_t meta_int(const fixture::File& f, const char* key) { return std::stol(f.meta(key)); }

template <class Scalar>
void run_conv2d_fixture(const char* file, std::ptrdiff_t pad_h, std::ptrdiff_t pad_w) {
  CAPTURE(file);
  fixture::File f(file);
  const auto x = as<Scalar>(f.get<float>("x"));
  const auto w = as<Scalar>(f.get<float>("weight"));
  const auto ref = f.get<Scalar>(out_name<Scalar>("y"));
  const auto xs = f.shape("x"), ws = f.shape("weight");
  nn::Conv2dOptions o;
  o.groups = meta_int(f, "groups");
  o.in_channels = static_cast<std::ptrdiff_t>(xs[1]);
  o.out_channels = static_cast<std::ptrdiff_t>(ws[0]);
  o.kernel_h = static_cast<std::ptrdiff_t>(ws[2]);
  o.kernel_w = static_cast<std::ptrdiff_t>(ws[3]);
  o.stride_h = o.stride_w = meta_int(f, "stride");
  o.pad_h = pad_h;
  o.pad_w = pad_w;
  o.dilation_h = o.dilation_w = meta_int(f, "dilation");
  const auto H = static_cast<std::ptrdiff_t>(xs[2]), W = static_cast<std::ptrdiff_t>(xs[3]);
  std::vector<Scalar> b;
  if (f.has("bias")) b = as<Scalar>(f.get<float>("bias"));
  Result<nn::Conv2d<Scalar>> conv = nn::Conv2d<Scalar>();
  if (meta_int(f, "batchnorm")) {
    conv = nn::Conv2d<Scalar>::create_with_batchnorm(
        cspan(w), cspan(b), cspan(as<Scalar>(f.get<float>("bn.weight"))),
        cspan(as<Scalar>(f.get<float>("bn.bias"))),
        cspan(as<Scalar>(f.get<float>("bn.running_mean"))),
        cspan(as<Scalar>(f.get<float>("bn.running_var"))), 1e-5, o);
  } else {
    conv = nn::Conv2d<Scalar>::create(cspan(w), cspan(b), o);
  }
  REQUIRE(conv.ok());
  REQUIRE(ref.size() == static_cast<std::size_t>(o.out_channels * o.out_h(H) * o.out_w(W)));
  const bool residual = meta_int(f, "residual") != 0;
  const auto act = meta_int(f, "relu") ? nn::Activation::relu : nn::Activation::none;
  for (int threads : {1, 2}) {
    ThreadPool pool(threads);
    std::vector<Scalar> y(ref.size()), scratch(conv.value().scratch_count(H, W, threads));
    if (residual) y = as<Scalar>(f.get<float>("residual"));
    conv.value().forward(x.data(), 1, H, W, y.data(), span(scratch), &pool, act, residual);
    check_close(file, y.data(), ref);
  }
}
}  // namespace

TEST_CASE_TEMPLATE("nn fixtures: Conv2d (+ folded BatchNorm, ReLU, residual) matches torch", Scalar,
                   float, double) {
  run_conv2d_fixture<Scalar>("nn/conv2d_stem.safetensors", 1, 1);
  run_conv2d_fixture<Scalar>("nn/conv2d_3x3.safetensors", 1, 1);
  run_conv2d_fixture<Scalar>("nn/conv2d_1x1.safetensors", 0, 0);
  run_conv2d_fixture<Scalar>("nn/conv2d_general.safetensors", 1, 2);
  run_conv2d_fixture<Scalar>("nn/conv2d_bottleneck_tail.safetensors", 0, 0);
}

TEST_CASE_TEMPLATE("nn fixtures: Conv1d matches torch.nn.Conv1d (k3 and DP's stride-2 downsample)",
                   Scalar, float, double) {
  for (const char* file : {"nn/conv1d_k3.safetensors", "nn/conv1d_downsample.safetensors"}) {
    CAPTURE(file);
    fixture::File f(file);
    const auto x = as<Scalar>(f.get<float>("x"));
    const auto w = as<Scalar>(f.get<float>("weight"));
    const auto b = as<Scalar>(f.get<float>("bias"));
    const auto ref = f.get<Scalar>(out_name<Scalar>("y"));
    const auto xs = f.shape("x"), ws = f.shape("weight");
    nn::Conv1dOptions o;
    o.in_channels = static_cast<std::ptrdiff_t>(ws[1]);
    o.out_channels = static_cast<std::ptrdiff_t>(ws[0]);
    o.kernel = static_cast<std::ptrdiff_t>(ws[2]);
    o.stride = meta_int(f, "stride");
    o.padding = meta_int(f, "padding");
    const auto T = static_cast<std::ptrdiff_t>(xs[2]);
    auto conv = nn::Conv1d<Scalar>::create(cspan(w), cspan(b), o);
    REQUIRE(conv.ok());
    std::vector<Scalar> y(ref.size()), scratch(conv.value().scratch_count(T, 1));
    REQUIRE(ref.size() == static_cast<std::size_t>(o.out_channels * o.out_length(T)));
    conv.value().forward(x.data(), 1, T, y.data(), span(scratch));
    check_close(file, y.data(), ref);
  }
}

TEST_CASE_TEMPLATE("nn fixtures: ConvTranspose1d matches DP's Upsample1d (k4, s2, p1)", Scalar,
                   float, double) {
  fixture::File f("nn/conv_transpose1d.safetensors");
  const auto x = as<Scalar>(f.get<float>("x"));
  const auto w = as<Scalar>(f.get<float>("weight"));
  const auto b = as<Scalar>(f.get<float>("bias"));
  const auto ref = f.get<Scalar>(out_name<Scalar>("y"));
  const auto xs = f.shape("x"), ws = f.shape("weight");
  nn::ConvTranspose1dOptions o;
  o.in_channels = static_cast<std::ptrdiff_t>(ws[0]);
  o.out_channels = static_cast<std::ptrdiff_t>(ws[1]);
  o.kernel = static_cast<std::ptrdiff_t>(ws[2]);
  o.stride = 2;
  o.padding = 1;
  const auto T = static_cast<std::ptrdiff_t>(xs[2]);
  CHECK(o.out_length(T) == 2 * T);
  auto conv = nn::ConvTranspose1d<Scalar>::create(cspan(w), cspan(b), o);
  REQUIRE(conv.ok());
  std::vector<Scalar> y(ref.size()), scratch(conv.value().scratch_count(T, 1));
  conv.value().forward(x.data(), 1, T, y.data(), span(scratch));
  check_close("ConvTranspose1d", y.data(), ref);
}

TEST_CASE_TEMPLATE("nn fixtures: activations match torch (ReLU exact; GELU erf/tanh, Mish, SiLU)",
                   Scalar, float, double) {
  fixture::File f("nn/activations.safetensors");
  const auto x = as<Scalar>(f.get<float>("x"));
  const std::pair<const char*, nn::Activation> acts[] = {{"relu", nn::Activation::relu},
                                                         {"gelu_erf", nn::Activation::gelu_erf},
                                                         {"gelu_tanh", nn::Activation::gelu_tanh},
                                                         {"mish", nn::Activation::mish},
                                                         {"silu", nn::Activation::silu}};
  for (const auto& entry : acts) {
    const char* name = entry.first;
    const nn::Activation act = entry.second;
    CAPTURE(name);
    auto y = x;
    nn::apply_activation(act, span(y));
    const auto ref = f.get<Scalar>(out_name<Scalar>(name));
    if (act == nn::Activation::relu) {
      check_exact(name, y.data(), ref);
    } else {
      check_close(name, y.data(), ref);
    }
    for (const Scalar v : y) CHECK(std::isfinite(v));
  }
}

namespace {
bool same_float(float a, float b) {
  return std::memcmp(&a, &b, sizeof a) == 0 || (std::isnan(a) && std::isnan(b));
}
}  // namespace

TEST_CASE("tanh in float gives fdlibm's tanhf bits (glibc 2.36's) one at a time and in blocks") {
  fixture::File f("nn/fdlibm_tanhf.safetensors");
  const auto x = f.get<float>("x");
  const auto want = f.get<float>("y");
  REQUIRE(x.size() == want.size());
  std::size_t wrong = 0;
  for (std::size_t i = 0; i < x.size(); ++i) wrong += !same_float(nn::tanh(x[i]), want[i]);
  CHECK(wrong == 0);

  // Every block length up to three vectors, at every offset within one: the tails included.
  const std::size_t lanes = nn::detail::kTanhLanes;
  std::vector<float> y(x.size());
  nn::detail::fdlibm_tanh(x.data(), y.data(), x.size());
  for (std::size_t i = 0; i < x.size(); ++i) wrong += !same_float(y[i], want[i]);
  for (std::size_t n = 1; n <= 3 * lanes; ++n) {
    for (std::size_t at = 0; at < lanes; ++at) {
      std::vector<float> in(x.begin() + static_cast<std::ptrdiff_t>(at * 97),
                            x.begin() + static_cast<std::ptrdiff_t>(at * 97 + n + 1));
      const float guard = in.back();
      nn::detail::fdlibm_tanh(in.data(), in.data(), n);  // in place
      for (std::size_t i = 0; i < n; ++i) wrong += !same_float(in[i], want[at * 97 + i]);
      wrong += !same_float(in[n], guard);  // nothing written past n
    }
  }
  CHECK(wrong == 0);

  // Where the platform's tanhf is fdlibm's too (glibc 2.36 on x86-64), one float in 251 of all 2^32.
  bool libm_is_fdlibm = true;
  for (std::size_t i = 0; i < x.size(); ++i) libm_is_fdlibm &= same_float(std::tanh(x[i]), want[i]);
  if (!libm_is_fdlibm) {
    MESSAGE("this platform's tanhf is not fdlibm's: the sweep against it is skipped");
    return;
  }
  std::vector<float> sweep(1 << 16), got(sweep.size());
  for (std::uint64_t base = 0; base < (std::uint64_t{1} << 32); base += 251 * sweep.size()) {
    for (std::size_t j = 0; j < sweep.size(); ++j) {
      const auto bits = static_cast<std::uint32_t>(base + 251 * j);
      std::memcpy(&sweep[j], &bits, sizeof bits);
    }
    nn::detail::fdlibm_tanh(sweep.data(), got.data(), sweep.size());
    for (std::size_t j = 0; j < sweep.size(); ++j)
      wrong += !same_float(got[j], std::tanh(sweep[j]));
  }
  CHECK(wrong == 0);
}

TEST_CASE(
    "gelu_tanh and mish over a span have the bits of the scalar function element by element, "
    "at every length across their chunk boundaries") {
  fixture::File f("nn/activations.safetensors");
  auto x = f.get<float>("x");
  const float inf = std::numeric_limits<float>::infinity();
  for (float v : {-1e30f, -30.0f, -5.0f, -1e-30f, 0.0f, 1e-30f, 3.0f, 19.999998f, 20.0f, 20.000002f,
                  40.0f, 88.8f, 1e30f, inf, -inf, std::nanf("")})
    x.push_back(v);
  const std::pair<nn::Activation, float (*)(float)> acts[] = {
      {nn::Activation::gelu_tanh, [](float v) { return nn::gelu_tanh(v); }},
      {nn::Activation::mish, [](float v) { return nn::mish(v); }}};
  for (const auto& entry : acts) {
    // Not a structured binding: C++17 lambdas (doctest's CAPTURE) cannot capture one.
    const nn::Activation act = entry.first;
    float (*const scalar)(float) = entry.second;
    CAPTURE(static_cast<int>(act));
    std::vector<float> want(x.size());
    for (std::size_t i = 0; i < x.size(); ++i) want[i] = scalar(x[i]);
    auto y = x;
    nn::apply_activation(act, span(y));
    std::size_t wrong = 0;
    for (std::size_t i = 0; i < x.size(); ++i) wrong += !same_float(y[i], want[i]);
    // Spans from the specials backwards, of every length to two chunks and one more.
    const std::size_t longest = 2 * nn::detail::kActivationChunk + 1;
    REQUIRE(x.size() >= longest);
    for (std::size_t n = 1; n <= longest; ++n) {
      const std::size_t at = x.size() - n;
      std::vector<float> part(x.begin() + static_cast<std::ptrdiff_t>(at), x.end());
      nn::apply_activation(act, span(part));
      for (std::size_t i = 0; i < n; ++i) wrong += !same_float(part[i], want[at + i]);
    }
    CHECK(wrong == 0);
  }
}

TEST_CASE_TEMPLATE(
    "nn fixtures: masked softmax matches torch; a fully masked row is zeros + status", Scalar,
    float, double) {
  fixture::File f("nn/softmax.safetensors");
  const auto x = as<Scalar>(f.get<float>("x"));
  std::size_t n_keep = 0;
  const auto keep = f.get_bool("keep", n_keep);
  const auto shp = f.shape("x");
  const auto rows = static_cast<std::ptrdiff_t>(shp[0]), cols = static_cast<std::ptrdiff_t>(shp[1]);
  auto y = x;
  CHECK(nn::softmax_rows(y.data(), rows, cols, cols, keep.get(), cols) == Status::fully_masked);
  check_close("softmax (masked)", y.data(), f.get<Scalar>(out_name<Scalar>("y")));
  for (std::ptrdiff_t c = 0; c < cols; ++c)
    CHECK(y[static_cast<std::size_t>(2 * cols + c)] == Scalar(0));
  CHECK(y[static_cast<std::size_t>(4 * cols + 17)] == Scalar(1));
  auto z = x;
  CHECK(nn::softmax_rows(z.data(), rows, cols, cols) == Status::ok);
  check_close("softmax", z.data(), f.get<Scalar>(out_name<Scalar>("y_nomask")));
}

TEST_CASE_TEMPLATE("nn fixtures: MultiheadAttention matches torch.nn.MultiheadAttention with masks",
                   Scalar, float, double) {
  fixture::File f("nn/multihead_attention.safetensors");
  const auto q = as<Scalar>(f.get<float>("query"));
  const auto k = as<Scalar>(f.get<float>("key"));
  const auto v = as<Scalar>(f.get<float>("value"));
  const auto E = static_cast<std::ptrdiff_t>(f.shape("query")[1]);
  const auto L = static_cast<std::ptrdiff_t>(f.shape("query")[0]);
  const auto S = static_cast<std::ptrdiff_t>(f.shape("key")[0]);
  auto mha = nn::MultiheadAttention<Scalar>::create(
      cspan(as<Scalar>(f.get<float>("in_proj_weight"))),
      cspan(as<Scalar>(f.get<float>("in_proj_bias"))),
      cspan(as<Scalar>(f.get<float>("out_proj.weight"))),
      cspan(as<Scalar>(f.get<float>("out_proj.bias"))), E, std::stol(f.meta("num_heads")));
  REQUIRE(mha.ok());
  std::size_t n1 = 0, n2 = 0;
  const auto kpm = f.get_bool("key_padding_mask", n1);
  const auto am = f.get_bool("attn_mask", n2);
  for (int threads : {1, 2}) {
    ThreadPool pool(threads);
    std::vector<Scalar> y(static_cast<std::size_t>(L * E)),
        scratch(mha.value().scratch_count(L, S, threads));
    nn::AttentionMasks masks;
    masks.key_padding = kpm.get();
    masks.attn = am.get();
    CHECK(mha.value().forward(q.data(), L, k.data(), v.data(), S, y.data(), masks, span(scratch),
                              &pool) == Status::ok);
    check_close("MultiheadAttention (masked)", y.data(), f.get<Scalar>(out_name<Scalar>("y")));
    CHECK(mha.value().forward(q.data(), L, k.data(), v.data(), S, y.data(), nn::AttentionMasks{},
                              span(scratch), &pool) == Status::ok);
    check_close("MultiheadAttention", y.data(), f.get<Scalar>(out_name<Scalar>("y_nomask")));
  }
}

TEST_CASE_TEMPLATE(
    "nn fixtures: attention() matches the AttentionExtractor pooling (scale 1/sqrt(E))", Scalar,
    float, double) {
  fixture::File f("nn/attention_pool.safetensors");
  const auto q = as<Scalar>(f.get<float>("q"));
  const auto k = as<Scalar>(f.get<float>("k"));
  const auto v = as<Scalar>(f.get<float>("v"));
  const auto L = static_cast<std::ptrdiff_t>(f.shape("q")[0]),
             E = static_cast<std::ptrdiff_t>(f.shape("q")[1]);
  const auto S = static_cast<std::ptrdiff_t>(f.shape("k")[0]);
  std::size_t n = 0;
  const auto keep = f.get_bool("keep", n);
  // The AttentionExtractor's mask says "attend"; AttentionMasks says "blocked".
  std::unique_ptr<bool[]> blocked(new bool[n]);
  for (std::size_t i = 0; i < n; ++i) blocked[i] = !keep[i];
  std::vector<Scalar> y(static_cast<std::size_t>(L * E)),
      scratch(nn::attention_scratch_count<Scalar>(L, S, E, E, 1));
  nn::AttentionMasks masks;
  masks.key_padding = blocked.get();
  const Scalar scale = Scalar(1) / std::sqrt(static_cast<Scalar>(E));
  CHECK(nn::attention<Scalar>(L, S, E, E, q.data(), E, k.data(), E, v.data(), E, y.data(), E, scale,
                              masks, span(scratch)) == Status::ok);
  check_close("attention pooling", y.data(), f.get<Scalar>(out_name<Scalar>("y")));
}

TEST_CASE_TEMPLATE("nn fixtures: Embedding reproduces torch.nn.Embedding exactly", Scalar, float,
                   double) {
  fixture::File f("nn/embedding.safetensors");
  const auto w = as<Scalar>(f.get<float>("weight"));
  const auto idx = f.get<std::int64_t>("idx");
  const auto ref = f.get<float>("y");
  const auto shp = f.shape("weight");
  auto e = nn::Embedding<Scalar>::create(cspan(w), static_cast<std::ptrdiff_t>(shp[0]),
                                         static_cast<std::ptrdiff_t>(shp[1]));
  REQUIRE(e.ok());
  std::vector<Scalar> y(ref.size());
  CHECK(e.value().forward(cspan(idx), span(y)) == Status::ok);
  check_exact("Embedding", y.data(), ref);
}

TEST_CASE_TEMPLATE("nn fixtures: avg_pool2d reproduces torch's AvgPool2d bit for bit", Scalar,
                   float, double) {
  fixture::File f("nn/avg_pool2d.safetensors");
  const auto x = as<Scalar>(f.get<float>("x"));
  const auto s = f.shape("x");
  const auto planes = static_cast<std::ptrdiff_t>(s[0] * s[1]);
  const auto H = static_cast<std::ptrdiff_t>(s[2]), W = static_cast<std::ptrdiff_t>(s[3]);
  const nn::Pool2dOptions k2{2, 0, 0}, k3{3, 2, 1};
  for (const auto& [opt, name] : {std::make_pair(k2, "y_k2"), std::make_pair(k3, "y_k3s2p1")}) {
    const auto ref = f.get<Scalar>(out_name<Scalar>(name));
    std::vector<Scalar> y(
        static_cast<std::size_t>(planes * opt.output_extent(H) * opt.output_extent(W)));
    REQUIRE(y.size() == ref.size());
    nn::avg_pool2d(x.data(), planes, H, W, opt, y.data());
    check_exact(name, y.data(), ref);
    ThreadPool pool(2);  // planes split over two threads: the same bits
    std::fill(y.begin(), y.end(), Scalar(7));
    nn::avg_pool2d(x.data(), planes, H, W, opt, y.data(), &pool);
    check_exact(name, y.data(), ref);
  }
}
